"""What every batched law shares: B loops' states, stepped where active, reset by mask.

A batched law (:class:`~dea_controller.laws.pbsmc.PbsmcBatch`,
:class:`~dea_controller.laws.pid.PidBatch`) keeps one state per loop as a tuple of (B,) arrays,
the error e_k = x_d - x last, and supplies its update over arrays (the one its scalar
controller runs). This base does the rest as the scalar controller does it per loop: a loop's
first step after a reset takes its own error as the previous one (no rate yet), a loop not
``active`` at a step keeps its state (its sample was not used), and :meth:`BatchController.reset`
restarts the loops of a mask only.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from dea_controller.laws.elementwise import BoolArray, FloatArray

State = tuple[FloatArray, ...]  # a law's state per loop, (B,) arrays, the error last


class BatchController(ABC):
    """B loops of one law, stepped together: what the batched loop steps.

    The batched form of :class:`~dea_controller.laws.base.Controller`; subclasses give
    :meth:`_update`.
    """

    kind: str

    def __init__(self, size: int, fields: int) -> None:
        """``size`` loops at rest, each with a state of ``fields`` numbers (zeros)."""
        if size < 1:
            msg = "a batch needs at least one controller"
            raise ValueError(msg)
        self._state: State = tuple(np.zeros(size) for _ in range(fields))
        self._fresh: BoolArray = np.ones(size, dtype=bool)  # no step since the reset
        self.saturated: BoolArray = np.zeros(size, dtype=bool)  # the bound, at the last step

    @property
    def size(self) -> int:
        """B, the number of loops."""
        return int(self._fresh.shape[0])

    def reset(self, mask: BoolArray | None = None) -> None:
        """Put the loops of ``mask`` (all, by default) at rest, as the scalar ``reset``."""
        keep = np.zeros(self.size, dtype=bool) if mask is None else ~mask
        self._state = tuple(np.where(keep, v, 0.0) for v in self._state)
        self._fresh = ~keep | self._fresh

    def step(
        self, reference: FloatArray, measurement: FloatArray, dt: FloatArray, active: BoolArray
    ) -> FloatArray:
        """Step the ``active`` loops by their ``dt`` (s); the outputs (B,), N.

        An inactive loop's output is not its law's (it was not stepped): the caller holds it.
        """
        error = reference - measurement
        previous = (*self._state[:-1], np.where(self._fresh, error, self._state[-1]))
        t = np.where(active, dt, 1.0)  # an inactive loop's dt may be 0
        output, unsaturated, state = self._update(previous, error, t)
        self._state = tuple(
            np.where(active, new, old) for new, old in zip(state, self._state, strict=True)
        )
        self._fresh &= ~active
        self.saturated = output != unsaturated
        return output

    @abstractmethod
    def _update(
        self, previous: State, error: FloatArray, dt: FloatArray
    ) -> tuple[FloatArray, FloatArray, State]:
        """The law's update: (output, unsaturated output, new state) of every loop."""
