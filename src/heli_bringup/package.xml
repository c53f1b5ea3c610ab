<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heli_bringup</name>
  <version>0.1.0</version>
  <description>How the Aero 2 IRLC graph is started: the heli command, graph definitions, orchestrator, bench and bag tools.</description>
  <maintainer email="heli-lab@example.org">heli_irlc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>heli_msgs_py</exec_depend>
  <exec_depend>heli_foxglove</exec_depend>
  <exec_depend>heli_bag</exec_depend>
  <exec_depend>heli_nodekit</exec_depend>
  <exec_depend>heli_sim</exec_depend>
  <exec_depend>heli_control</exec_depend>
  <exec_depend>heli_driver</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
