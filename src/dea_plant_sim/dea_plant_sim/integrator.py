"""Exponential Rosenbrock-Euler integration of stiff plant models.

The DEA model of eq. (15) is stiff: the Maxwell time constants eta_i / k_i of
Table 1 span about 0.13 ms to 106 s. An exponential integrator treats the
linear part exactly, so a 1 kHz control rate does not have to resolve the
fastest branch.

One step of length h, with the input u held constant over it (zero-order
hold), J = df/dx(x0, u) and f0 = f(x0, u), is::

    x1 = x0 + h phi1(h J) f0,     phi1(M) = M^-1 (e^M - I)

computed with a single matrix exponential of the augmented matrix::

    expm(h [[J, f0], [0, 0]]) = [[e^{hJ}, h phi1(hJ) f0], [0, 1]]

The step is exact when f is affine in x (f = A x + g with constant input)
and second-order accurate otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm  # type: ignore[import-untyped, unused-ignore]

FloatArray = NDArray[np.float64]

ParamsT = TypeVar("ParamsT")

DynamicsFn = Callable[[float, FloatArray, float, ParamsT], FloatArray]
"""``f(t, x, u, params) -> dx/dt`` (python-control ``updfcn`` style)."""
JacobianFn = Callable[[float, FloatArray, float, ParamsT], FloatArray]
"""``J(t, x, u, params) -> df/dx`` with shape (n, n)."""


class ExponentialEulerStepper(Generic[ParamsT]):
    """Exponential Rosenbrock-Euler stepper with zero-order-hold input.

    Args:
        dynamics: ``f(t, x, u, params)`` returning dx/dt, shape (n,).
        jacobian: ``J(t, x, u, params)`` returning df/dx, shape (n, n).
        substeps: Number of equal sub-steps each :meth:`step` is split into
            (the Jacobian is re-evaluated at each); must be an int >= 1.

    Raises:
        ValueError: If ``substeps`` is not an integer >= 1.

    """

    def __init__(
        self,
        dynamics: DynamicsFn[ParamsT],
        jacobian: JacobianFn[ParamsT],
        substeps: int = 1,
    ) -> None:
        """Store the model callables and the number of sub-steps."""
        if isinstance(substeps, bool) or not isinstance(substeps, int):
            msg = f"substeps must be an int, got {substeps!r}"
            raise ValueError(msg)
        if substeps < 1:
            msg = f"substeps must be >= 1, got {substeps!r}"
            raise ValueError(msg)
        self._dynamics = dynamics
        self._jacobian = jacobian
        self._substeps = substeps
        self._aug: FloatArray = np.zeros((0, 0), dtype=np.float64)

    @property
    def substeps(self) -> int:
        """Number of sub-steps per :meth:`step`."""
        return self._substeps

    def step(self, t: float, x: FloatArray, u: float, dt: float, params: ParamsT) -> FloatArray:
        """Advance the state from ``t`` to ``t + dt`` with ``u`` held constant.

        Args:
            t: Start time (s).
            x: State at ``t``, shape (n,) (SI units of the model).
            u: Input held over the step (V for the DEA model).
            dt: Step length (s), finite and > 0.
            params: Model parameters passed through to the callables.

        Returns:
            A new array with the state at ``t + dt``; ``x`` is not modified.

        Raises:
            ValueError: If ``dt`` is not finite and > 0, ``u`` is not finite, or
                ``x`` is not a 1-D array.

        """
        if not (math.isfinite(dt) and dt > 0.0):
            msg = f"dt must be finite and > 0, got {dt!r}"
            raise ValueError(msg)
        if not math.isfinite(u):
            msg = f"input u must be finite, got {u!r}"
            raise ValueError(msg)
        state = np.array(x, dtype=np.float64)
        if state.ndim != 1:
            msg = f"x must be a 1-D state vector, got shape {state.shape}"
            raise ValueError(msg)
        n = state.shape[0]
        if self._aug.shape != (n + 1, n + 1):
            self._aug = np.zeros((n + 1, n + 1), dtype=np.float64)
        aug = self._aug  # last row stays zero
        h = dt / self._substeps
        for i in range(self._substeps):
            ti = t + i * h
            f0 = self._dynamics(ti, state, u, params)
            jac = self._jacobian(ti, state, u, params)
            # augmented matrix: h J top left, h f0 last column, zero last row
            np.multiply(jac, h, out=aug[:n, :n])
            np.multiply(f0, h, out=aug[:n, n])
            # last column of expm(...) is h phi1(hJ) f0
            state += expm(aug)[:n, n]
        return state
