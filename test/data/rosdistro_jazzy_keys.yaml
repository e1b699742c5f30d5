# rosdep keys and Jazzy packages that package.xml depends on, copied from
# ros/rosdistro at 8468e88ccd523427f9131e39d2af0938f1c298b2 (2026-08-22): each key with the file of that
# commit that defines it (rosdep/base.yaml, rosdep/python.yaml: rosdep keys;
# jazzy/distribution.yaml: a package released into Jazzy). A dependency added
# to package.xml is checked there and added here (test_package.py).
# `ament_python` is in none of them: it is a build type, declared in <export>.
ament_index_python: jazzy/distribution.yaml
builtin_interfaces: jazzy/distribution.yaml
diagnostic_msgs: jazzy/distribution.yaml
geometry_msgs: jazzy/distribution.yaml
launch: jazzy/distribution.yaml
launch_ros: jazzy/distribution.yaml
mcap-ros2-support: rosdep/python.yaml
python3-hypothesis: rosdep/python.yaml
python3-matplotlib: rosdep/python.yaml
python3-numpy: rosdep/python.yaml
python3-pymavlink-pip: rosdep/python.yaml
python3-pytest: rosdep/python.yaml
python3-rosbags-pip: rosdep/python.yaml
python3-scipy: rosdep/python.yaml
python3-serial: rosdep/python.yaml
python3-tqdm: rosdep/python.yaml
python3-yaml: rosdep/python.yaml
rcl_interfaces: jazzy/distribution.yaml
rclpy: jazzy/distribution.yaml
rosgraph_msgs: jazzy/distribution.yaml
sensor_msgs: jazzy/distribution.yaml
std_msgs: jazzy/distribution.yaml
std_srvs: jazzy/distribution.yaml
visualization_msgs: jazzy/distribution.yaml
