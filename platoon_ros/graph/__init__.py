"""The run engine: a scenario through the ROS graph, the layer under the ``platoon`` command."""
