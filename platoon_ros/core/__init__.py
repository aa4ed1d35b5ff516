"""
ROS-free core: the paper's equations, the plant.

Scenarios and the offline simulator (numpy only).
"""
