"""Runs to MCAP bags (rosbag2 layout) and back: the recorder node, bag writer, reader, recovery."""
