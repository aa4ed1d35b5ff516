"""Plots and reports of runs (matplotlib, no ROS)."""
