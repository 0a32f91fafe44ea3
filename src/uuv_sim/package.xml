<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uuv_sim</name>
  <version>0.1.0</version>
  <description>Offline closed-loop runner, rosbag2 (MCAP) tools and the uuv-sim / uuv-bag command lines.</description>
  <maintainer email="dev@example.com">UUV SIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>uuv_common</exec_depend>
  <exec_depend>uuv_plant</exec_depend>
  <exec_depend>uuv_observer</exec_depend>
  <exec_depend>uuv_controller</exec_depend>
  <exec_depend>uuv_reference</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Dask distributed (campaign scale-out); the Debian/Ubuntu package name, not yet checked against rosdistro. -->
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pydantic</exec_depend>
  <!-- rosbags is not packaged by Debian/Ubuntu; pip-style rosdep key, not yet checked against rosdistro. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
