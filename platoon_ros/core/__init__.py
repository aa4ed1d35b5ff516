"""ROS-free core: the paper's equations, the plant, scenarios and the offline simulator (numpy only)."""
