"""Reference generation and closed-loop position control of a DEA (PBSMC, PID, open loop).

Everything in this package except the ``*_node`` modules, ``ros_io``, ``run_monitor`` and
``sweep`` is ROS-free: numpy/scipy, and rosbags/mcap/PyYAML for the ``bag_*`` modules.
"""
