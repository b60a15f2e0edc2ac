"""Reference generation and closed-loop position control of a DEA (PBSMC, PID, open loop).

Everything in this package except the ``*_node`` modules and ``ros_io`` is ROS-free
(numpy/scipy only).
"""
