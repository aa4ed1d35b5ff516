"""Bags: MCAP files in the rosbag2 Jazzy layout (writer, reader, metadata)."""
