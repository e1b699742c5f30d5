<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>orni_aero</name>
  <version>0.1.0</version>
  <description>
    Onboard, real-time aerodynamics of a flapping-wing aircraft (DeLaurier's
    Modified Strip Theory): live lift, thrust, power and stall state from flap
    angle and airspeed, MAVLink log replay, and kinematic optimization.
  </description>
  <maintainer email="orni-aero@users.noreply.example">orni_aero developers</maintainer>
  <license file="LICENSE">Apache-2.0</license>
  <!-- The measured wing data of Yeo et al. (2011), digitized by
       PteraSoftware's authors, travel with their own licence. -->
  <license file="orni_aero/validation/data/yeo2011/LICENSE-PteraSoftware.txt">MIT</license>

  <!-- The build type is ament_python (<export> below): no buildtool_depend,
       since ament_python is no rosdep key and `rosdep install` would fail. -->

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosdep keys checked against ros/rosdistro rosdep/python.yaml (2026-08):
       pymavlink is only there as a pip key. -->
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <!-- PX4 ULog replay (.ulg) needs pyulog, which has no rosdep key:
       pip install pyulog (orni-aero says so when it is missing). -->
  <!-- serial links (/dev/ttyACM0,921600) -->
  <exec_depend>python3-serial</exec_depend>
  <!-- rosbag2 in and out (orni-aero replay with a bag): rosbags reads bags
       and provides the message definitions; MCAP is written by our own
       writer. The tests also read bags with PyPI's mcap package. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- launch/orni_aero.launch.py only -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- The tests read bags with PyPI's mcap package, which has no rosdep key
       of its own: mcap-ros2-support (a pip key) installs it. -->
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
