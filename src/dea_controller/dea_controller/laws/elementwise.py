"""What the control laws' arithmetic is written with, for one value or a batch (an array).

Each law's update is written once (e.g. :func:`~dea_controller.laws.pbsmc.pbsmc_update`) in
``+ - * /`` and the three operations here, so the controller a node runs (floats) and the
batched one the offline work runs (numpy arrays, one element per simulated loop) compute the
same numbers. On floats they take Python's own ``min``/``max``/``math.exp`` (a node's step stays
a few microseconds); on arrays numpy's element-wise forms.
"""

from __future__ import annotations

import math
from typing import TypeVar, cast

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# a float for one loop, a (B,) array for B loops
Value = TypeVar("Value", float, FloatArray)


def clamp(value: Value, lower: Value | float, upper: Value | float) -> Value:
    """``value`` limited to [lower, upper] (element-wise)."""
    if isinstance(value, float):
        return min(max(value, lower), upper)
    return cast("FloatArray", np.minimum(np.maximum(value, lower), upper))


def select(condition: bool | BoolArray, if_true: Value, if_false: Value) -> Value:
    """``if_true`` where ``condition`` holds, else ``if_false`` (element-wise)."""
    if isinstance(if_true, float):
        return if_true if condition else if_false
    return cast("FloatArray", np.where(condition, if_true, if_false))


def exp(value: Value) -> Value:
    """The exponential of ``value`` (element-wise)."""
    if isinstance(value, float):
        return math.exp(value)
    return cast("FloatArray", np.exp(value))
