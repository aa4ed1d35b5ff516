"""
Bags: MCAP files in the rosbag2 Jazzy layout that ``ros2 bag info/play`` accept.

- :mod:`~platoon_ros.bag.writer`: :class:`BagWriter` writes a bag directory (metadata.yaml,
  split ``.mcap`` files, zstd/lz4 chunks flushed often enough to survive a kill). ROS-free.
- :mod:`~platoon_ros.bag.reader`: :class:`BagReader` reads one back in log-time order,
  recovering truncated files; :class:`BagError` for anything that is not a readable bag.
  ROS-free.
- :mod:`~platoon_ros.bag.decode`: recorded bytes to message objects (rclpy).
- :mod:`~platoon_ros.bag.ros_qos`: QoS between rclpy and the bag, rosbag2's adaptation rules.
- :mod:`~platoon_ros.bag.player`: :class:`Player` republishes a bag with its timing and /clock.

The recorder node is :mod:`platoon_ros.nodes.recorder`; ``platoon play`` is
:mod:`platoon_ros.cli.play`.
"""
