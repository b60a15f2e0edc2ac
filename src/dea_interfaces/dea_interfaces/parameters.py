"""A node's parameters as data (ROS-free): each declared once, checked by :func:`validate`.

A :class:`ParameterSpec` is everything the suite says about one parameter: name, default (its
type is the parameter's type), SI unit, the values allowed (a numeric :class:`Range` or a set
of :class:`Choices`), whether it is read-only, and a description. From that one declaration come
the ROS descriptor (:func:`dea_interfaces.node_runtime.declare_parameters`, with the range as
``floating_point_range`` / ``integer_range``), the check of a value with its reason
(:func:`validate`, at start-up and on ``ros2 param set``), and the tables of
``docs/topics-and-parameters.md`` (:mod:`dea_interfaces.parameter_docs`). ROS-free code (a law's
builder, the tuner) reads the same tables without starting ROS.

ROS ranges are inclusive at both ends. An open end (``> 0``) is declared to ROS as the nearest
inclusive one (``from_value=0.0``), and :func:`validate` keeps the exact check; an integer's
open end is exact (``> 0`` is ``from_value=1``). An unbounded end is declared as +-inf (a float)
or the int64 limit (an integer). A floating-point value must always be finite.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

ParameterValue = float | int | bool | str
Number = float | int

INT64_MIN = -(2**63)
INT64_MAX = 2**63 - 1


def _number(value: Number) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Range:
    """The numbers a parameter may take: ``low`` to ``high``, either end open or absent."""

    low: Number | None = None  # None: no lower bound
    high: Number | None = None  # None: no upper bound
    low_open: bool = False  # True: low itself is refused
    high_open: bool = False  # True: high itself is refused

    def __post_init__(self) -> None:
        """Refuse an empty range."""
        if self.low is not None and self.high is not None and not self.low <= self.high:
            msg = f"a range's low end must not be above its high end, got {self}"
            raise ValueError(msg)

    def contains(self, value: Number) -> bool:
        """Whether ``value`` lies in the range."""
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    def inclusive_bounds(self, integer: bool) -> tuple[Number, Number]:
        """The nearest inclusive range, as a ROS descriptor carries it (see the module)."""
        if integer:
            low = INT64_MIN if self.low is None else int(self.low) + int(self.low_open)
            high = INT64_MAX if self.high is None else int(self.high) - int(self.high_open)
            return low, high
        low_f = -math.inf if self.low is None else float(self.low)
        high_f = math.inf if self.high is None else float(self.high)
        return low_f, high_f

    def __str__(self) -> str:
        """E.g. ``> 0``, ``>= 0``, ``(0, 100000]``, ``any``."""
        if self.low is None and self.high is None:
            return "any"
        if self.high is None:
            assert self.low is not None
            return f"{'>' if self.low_open else '>='} {_number(self.low)}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {_number(self.high)}"
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        return f"{left}{_number(self.low)}, {_number(self.high)}{right}"


POSITIVE = Range(0, None, low_open=True)
NON_NEGATIVE = Range(0, None)
ANY = Range()
PORT_NUMBERS = Range(0, 65535)


@dataclass(frozen=True)
class Choices:
    """The strings a parameter may take."""

    values: tuple[str, ...]

    def __str__(self) -> str:
        """E.g. ``one of realtime, lockstep``."""
        return "one of " + ", ".join(self.values)


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter, declared once (see the module)."""

    name: str
    default: ParameterValue  # its type is the parameter's type
    description: str
    read_only: bool = False
    unit: str = ""  # SI ("V", "m", "s", "Hz", "N/m"), or "" for none
    allowed: Range | Choices | None = None  # None: any value of the type (a float: finite)

    def __post_init__(self) -> None:
        """Refuse a declaration whose range does not fit its type or excludes its default."""
        numeric = _is_numeric(self.default)
        if isinstance(self.allowed, Range) and not numeric:
            msg = f"{self.name}: a range is for a number, not {type(self.default).__name__}"
            raise TypeError(msg)
        if isinstance(self.allowed, Choices) and not isinstance(self.default, str):
            msg = f"{self.name}: choices are for a string, not {type(self.default).__name__}"
            raise TypeError(msg)
        validate(self, self.default)

    @property
    def type_name(self) -> str:
        """``float``, ``int``, ``bool`` or ``str``: the parameter's type."""
        return type(self.default).__name__

    @property
    def constraint(self) -> str:
        """The values allowed, in words with the unit: ``> 0 s``, ``one of udp, serial``."""
        if self.allowed is None:
            return "finite" if isinstance(self.default, float) else ""
        if self.allowed == ANY:
            return "finite" if isinstance(self.default, float) else ""
        text = str(self.allowed)
        return f"{text} {self.unit}" if self.unit and isinstance(self.allowed, Range) else text

    @property
    def full_description(self) -> str:
        """The description as ROS shows it: the unit first (``Hz; samples per second``)."""
        return f"{self.unit}; {self.description}" if self.unit else self.description


def _is_numeric(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def validate(spec: ParameterSpec, value: object, node: str = "") -> None:
    """ValueError unless ``value`` is one ``spec`` allows; the reason names the parameter.

    E.g. ``plant_sim: sample_rate must be in (0, 100000] Hz, got -5.0``. ``node`` (its name)
    opens the reason when given.
    """
    where = f"{node}: " if node else ""
    expected = type(spec.default)
    if type(value) is not expected:
        hint = " (write a float with a decimal point, e.g. 80.0)" if expected is float else ""
        article = "an" if expected is int else "a"
        msg = f"{where}{spec.name} must be {article} {expected.__name__}{hint}, got {value!r}"
        raise ValueError(msg)
    if isinstance(value, float) and not math.isfinite(value):
        msg = f"{where}{spec.name} must be finite ({spec.constraint}), got {value!r}"
        raise ValueError(msg)
    allowed = spec.allowed
    if isinstance(allowed, Range) and isinstance(value, int | float):
        if not allowed.contains(value):
            shown = str(allowed)
            words = f"in {shown}" if shown[0] in "([" else shown
            unit = f" {spec.unit}" if spec.unit else ""
            msg = f"{where}{spec.name} must be {words}{unit}, got {value!r}"
            raise ValueError(msg)
    elif isinstance(allowed, Choices) and value not in allowed.values:
        msg = f"{where}{spec.name} must be {allowed}, got {value!r}"
        raise ValueError(msg)


def validate_all(
    specs: Iterable[ParameterSpec], values: Mapping[str, object], node: str = ""
) -> None:
    """:func:`validate` every spec's value in ``values`` (those it has)."""
    for spec in specs:
        if spec.name in values:
            validate(spec, values[spec.name], node)


def defaults(specs: Iterable[ParameterSpec]) -> dict[str, ParameterValue]:
    """Each spec's default, by name."""
    return {spec.name: spec.default for spec in specs}


REALTIME_PRIORITY_PARAMETER = "realtime_priority"
REALTIME_PRIORITY_DESCRIPTION = (
    "1-99: run the node's threads under SCHED_FIFO at this priority (needs "
    "CAP_SYS_NICE or an rtprio limit); 0 = leave the scheduler alone"
)
REALTIME_PRIORITY = ParameterSpec(
    REALTIME_PRIORITY_PARAMETER,
    0,
    REALTIME_PRIORITY_DESCRIPTION,
    read_only=True,
    allowed=Range(0, 99),
)
EXECUTOR_PARAMETER = "executor"
EXECUTORS = ("events", "single_threaded")
EXECUTOR_DESCRIPTION = (
    "events: rclpy's EventsExecutor (the default, but for the recorder and a node with a "
    "guard condition); single_threaded: rclpy's SingleThreadedExecutor"
)
EXECUTOR = ParameterSpec(
    EXECUTOR_PARAMETER,
    EXECUTORS[0],
    EXECUTOR_DESCRIPTION,
    read_only=True,
    allowed=Choices(EXECUTORS),
)
EXIT_ACK_TIMEOUT_PARAMETER = "exit_ack_timeout"
EXIT_ACK_TIMEOUT_DESCRIPTION = (
    "the longest the node's exit waits for its reliable readers to acknowledge its "
    "last messages (a wall-clock node's; a reader that lags further loses them)"
)
# 3 s by default: see dea_interfaces.node_runtime.ACK_TIMEOUT for why
EXIT_ACK_TIMEOUT = ParameterSpec(
    EXIT_ACK_TIMEOUT_PARAMETER,
    3.0,
    EXIT_ACK_TIMEOUT_DESCRIPTION,
    read_only=True,
    unit="s",
    allowed=NON_NEGATIVE,
)
STATS_FILE_PARAMETER = "stats_file"
STATS_FILE_DESCRIPTION = "path; at exit, the node's counts and statistics as JSON (empty: none)"
STATS_FILE = ParameterSpec(STATS_FILE_PARAMETER, "", STATS_FILE_DESCRIPTION, read_only=True)
