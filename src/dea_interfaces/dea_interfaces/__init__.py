"""Messages of the DEA position-control suite, and the contract and runtime every node shares.

Beside the generated ``msg`` package: :mod:`~dea_interfaces.contract` (topic names, message
types, the meaning of a stamp, the voltage limit; ROS-free), :mod:`~dea_interfaces.qos` (the
topics' QoS), :mod:`~dea_interfaces.command_freshness` (which commands may act; ROS-free),
:mod:`~dea_interfaces.node_runtime` (a node's process: parameters, SCHED_FIFO, signals, stats
file), :mod:`~dea_interfaces.loop_timing` and :mod:`~dea_interfaces.blas_threads` (ROS-free).
The simulator, the hardware driver and the controllers all import them; nothing here imports
those packages. Importing any of these modules changes nothing in the process.
"""
