"""
platoon_ros: a vehicle platoon on ROS 2 with the dynamics-decoupling controller of Sabau et al.

Layers: ``core`` (pure numpy: the paper's equations, plant, scenarios, offline simulator),
``nodes`` (one ROS 2 node per module), ``bag`` (MCAP in rosbag2 layout), ``report`` (plots),
``graph`` (the run engine, a library: ``graph.run``), ``cli`` (the ``platoon`` command, its face;
docs/architecture.md, "Layers").
"""
