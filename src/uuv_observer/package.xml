<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uuv_observer</name>
  <version>0.1.0</version>
  <description>Output-feedback observer of eq. (29): a pure-numpy core and its rclpy node.</description>
  <maintainer email="dev@example.com">UUV SIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>uuv_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- ROS runtime of the thin node module; the algorithm core does not import rclpy. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
