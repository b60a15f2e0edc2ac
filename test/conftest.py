"""Shared test set-up: the workspace's packages come from install/ (``source env.sh``)."""

from dea_interfaces.blas_threads import limit_blas_threads

# the tests step the plant in this process, as a node would: with one BLAS thread
limit_blas_threads()
