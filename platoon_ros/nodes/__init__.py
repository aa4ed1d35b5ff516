"""ROS 2 nodes, one per module: thin wrappers that call platoon_ros.core."""
