"""Simulated planar dielectric elastomer actuator (DEA): a ROS-free core and its node.

The core (``model``, ``integrator``, ``sensor``, ``plant``, ``blas_threads``) uses numpy and
scipy only.
"""
