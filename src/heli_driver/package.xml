<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heli_driver</name>
  <version>0.1.0</version>
  <description>Quanser Aero 2 hardware driver (HIL API) with safety layer and an emulated board.</description>
  <maintainer email="heli-lab@example.org">heli_irlc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>heli_msgs_py</exec_depend>
  <exec_depend>heli_nodekit</exec_depend>
  <exec_depend>heli_sim</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
