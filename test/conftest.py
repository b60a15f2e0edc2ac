"""Shared test set-up: the workspace's packages come from install/ (``source env.sh``)."""

import os

# Small-matrix numerics are slower with OpenBLAS threads (see dea_plant_sim/__init__.py);
# pytest may import numpy before the package gets the chance to say so.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
