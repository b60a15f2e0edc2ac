"""Simulated planar dielectric elastomer actuator (DEA): a ROS-free core and its node.

The core (``model``, ``integrator``, ``sensor``, ``plant``) uses numpy and scipy only.
"""

import os

# The plant's matrices are 7 x 7. OpenBLAS's threads make products of that size slower, not
# faster, and on a 2-core machine that also runs the other nodes they spin against them: one
# integration step took 1.2 ms multi-threaded and 0.06 ms single-threaded. This only takes
# effect if numpy is not imported yet, and never overrides a user's own setting.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
