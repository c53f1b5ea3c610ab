<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heli_nodekit</name>
  <version>0.1.0</version>
  <description>What every node of the graph is made of: parameter specs, health and /diagnostics, the expected-publisher guard, peers' parameters, loop publishers and the intra-process bus, the node runner, DDS settings.</description>
  <maintainer email="heli-lab@example.org">heli_irlc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>heli_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
