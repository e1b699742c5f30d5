"""mavlink_bridge and aero_node (and optimizer_node if asked) with the
package's params file.

    ros2 launch orni_aero orni_aero.launch.py
    ros2 launch orni_aero orni_aero.launch.py mavlink_url:=/dev/ttyACM0,921600 \
        params_file:=/path/to/my_ornithopter.yaml namespace:=orni optimizer:=true
    ros2 launch orni_aero orni_aero.launch.py mavlink_url:=flight.tlog use_sim_time:=true
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("orni_aero"), "config",
                                  "ornithopter.yaml")
    params = LaunchConfiguration("params_file")
    namespace = LaunchConfiguration("namespace")
    sim_time = {"use_sim_time": LaunchConfiguration("use_sim_time")}
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="the one configuration file of every node"),
        DeclareLaunchArgument("mavlink_url", default_value="udpin:0.0.0.0:14550",
                              description="flight controller link or log file"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the nodes and their topics"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="true when a log replay publishes /clock"),
        DeclareLaunchArgument("optimizer", default_value="false",
                              description="also start optimizer_node (its service)"),
        Node(package="orni_aero", executable="mavlink_bridge", namespace=namespace,
             output="screen",
             parameters=[params, sim_time, {"mavlink.url": LaunchConfiguration("mavlink_url")}]),
        Node(package="orni_aero", executable="aero_node", namespace=namespace, output="screen",
             parameters=[params, sim_time]),
        Node(package="orni_aero", executable="optimizer_node", namespace=namespace,
             output="screen", parameters=[params, sim_time],
             condition=IfCondition(LaunchConfiguration("optimizer"))),
    ])
