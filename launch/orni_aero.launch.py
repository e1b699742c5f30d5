"""mavlink_bridge and aero_node with the package's params file.

    ros2 launch orni_aero orni_aero.launch.py
    ros2 launch orni_aero orni_aero.launch.py mavlink_url:=/dev/ttyACM0,921600 \
        params_file:=/path/to/my_ornithopter.yaml
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("orni_aero"), "config",
                                  "ornithopter.yaml")
    params = LaunchConfiguration("params_file")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="the one configuration file of both nodes"),
        DeclareLaunchArgument("mavlink_url", default_value="udpin:0.0.0.0:14550",
                              description="flight controller link or log file"),
        Node(package="orni_aero", executable="mavlink_bridge", output="screen",
             parameters=[params, {"mavlink.url": LaunchConfiguration("mavlink_url")}]),
        Node(package="orni_aero", executable="aero_node", output="screen",
             parameters=[params]),
    ])
