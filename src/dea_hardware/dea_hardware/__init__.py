"""The DEA rig's driver. ``safety`` is ROS-free (standard library only)."""
