"""Simulated planar dielectric elastomer actuator (DEA): a ROS-free core and its node.

Everything but ``plant_sim_node`` is ROS-free, so that identification, tuning and the tests
can simulate the plant without a ROS graph (``test/test_layout.py`` checks it). The plant
itself (``model``, ``integrator``, ``sensor``, ``plant``) needs numpy and scipy only; the
batched step (``batch_kernel``, used by ``batch`` and ``identification``) also needs numba,
which no node imports. One BLAS thread per node comes from ``dea_interfaces.blas_threads``.
"""
