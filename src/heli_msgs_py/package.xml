<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heli_msgs_py</name>
  <version>0.1.0</version>
  <description>The graph's interface for the Aero 2 IRLC project: topic names, QoS, joint names, array layouts, bag schema helpers.</description>
  <maintainer email="heli-lab@example.org">heli_irlc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap is not in rosdep: the pip key; pip install mcap (requirements.txt) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- the bag's chunk compressions (heli_msgs_py/mcap_writer.py) -->
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <!-- foxglove-sdk (the live view's WebSocket server, heli_foxglove): the pip key -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
