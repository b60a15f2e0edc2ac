"""Recorded runs to figures (ROS-free): eq. (17), the paper's numbers, report, identification."""
