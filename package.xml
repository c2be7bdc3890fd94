<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sma_laguerre_control</name>
  <version>0.2.0</version>
  <description>
    Laguerre-based adaptive predictive control (DF-RLS identification, predictive law) of
    Shape Memory Alloy wire actuators, with simulated rigs, ROS 2 nodes and rosbag analysis.
  </description>
  <maintainer email="maintainers@sma-laguerre-control.invalid">sma_laguerre_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <!-- rosbags (reading and writing bags without rosbag2) has no rosdep key: setup.py's
       install_requires brings it with pip (requirements.txt pins it). -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-mypy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
