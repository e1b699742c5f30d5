"""ROS 2 adapters over the ROS-free core: message in, core call, message out."""
