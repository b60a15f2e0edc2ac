"""``ros2 run dea_controller reference_generator``: publishes x_d(t) ahead of the loop.

Samples are published every 1/``publish_rate`` s of trajectory time (100 Hz by default: the
controller interpolates between them with a cubic Hermite spline on the published velocities,
which for a 4 Hz sine is within 1e-5 of the amplitude, and every message it handles costs the
loop time), always ``lookahead`` s ahead of the node's clock, so the controller finds the
reference for each displacement sample already buffered and the generator is never on the
loop's critical path. The topic is transient
local: a controller that starts later still receives the samples published before it.

Trajectory time starts at 0 s of sim time with ``use_sim_time`` (the lockstep plant's clock
starts there) and at the node's start on the wall clock. With ``duration`` > 0 the node
publishes the trajectory up to that time and exits once its clock has passed it.
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from dea_controller.loop.reference import WAVEFORMS, Trajectory, make_trajectory
from dea_interfaces.contract import REFERENCE_TOPIC, set_stamp
from dea_interfaces.msg import Reference
from dea_interfaces.node_runtime import declare_parameters, run_node, write_stats_file
from dea_interfaces.parameters import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    REALTIME_PRIORITY,
    STATS_FILE,
    Choices,
    ParameterSpec,
)
from dea_interfaces.qos import REFERENCE_HISTORY_DEPTH, REFERENCE_QOS

_TICK = 0.05  # s of wall-clock time: how often the published horizon is extended
PARAMETERS: tuple[ParameterSpec, ...] = (
    *(
        ParameterSpec(name, default, description, read_only=True, unit=unit, allowed=allowed)
        for name, default, unit, allowed, description in (
            ("waveform", "sine", "", Choices(WAVEFORMS), "the trajectory's shape"),
            (
                "amplitude",
                1.0e-4,
                "m",
                ANY,
                "A of eq. (A.4) (half the peak-to-peak stroke; step height)",
            ),
            ("offset", 1.5e-4, "m", ANY, "B of eq. (A.4) (mid-stroke; the level before a step)"),
            ("frequency", 1.0, "Hz", POSITIVE, "f of the sine"),
            ("period", 12.0, "s", POSITIVE, "period of the triangle"),
            ("step_time", 0.0, "s", ANY, "time of the step"),
            ("duration", 0.0, "s", NON_NEGATIVE, "trajectory length, 0 = forever"),
            (
                "publish_rate",
                100.0,
                "Hz",
                POSITIVE,
                "reference samples per second of trajectory time (the controller interpolates)",
            ),
            (
                "lookahead",
                0.5,
                "s",
                POSITIVE,
                f"how far ahead of the node's clock samples are published ((lookahead + "
                f"{2 * _TICK:g} s) * publish_rate below the topic's history of "
                f"{REFERENCE_HISTORY_DEPTH})",
            ),
        )
    ),
    # The generator is part of a wall-clock loop: under a SCHED_FIFO plant and controller on a
    # busy machine it was starved for over a second at a time, longer than its lookahead, and
    # the controller held a stale reference for 600 of 3800 samples.
    REALTIME_PRIORITY,
    STATS_FILE,
)


class ReferenceGeneratorNode(Node):
    """Publishes ``dea/reference`` ahead of time."""

    def __init__(self) -> None:
        """Declare and validate the parameters, publish the first lookahead window."""
        super().__init__("reference_generator")
        values = declare_parameters(self, PARAMETERS)
        self._trajectory: Trajectory = make_trajectory(
            str(values["waveform"]),
            amplitude=float(values["amplitude"]),
            offset=float(values["offset"]),
            frequency=float(values["frequency"]),
            period=float(values["period"]),
            step_time=float(values["step_time"]),
        )
        rate, lookahead, duration = (
            float(values["publish_rate"]),
            float(values["lookahead"]),
            float(values["duration"]),
        )
        if not (lookahead + 2 * _TICK) * rate < REFERENCE_HISTORY_DEPTH:
            msg = (
                f"(lookahead + {2 * _TICK:g} s) * publish_rate must be below the topic's history "
                f"of {REFERENCE_HISTORY_DEPTH} samples, got {lookahead} s at {rate:g} Hz"
            )
            raise ValueError(msg)
        self._period_ns = round(1e9 / rate)
        self._lookahead_ns = round(lookahead * 1e9)
        self._end_ns: int | None = round(duration * 1e9) if duration > 0.0 else None
        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._origin_ns = 0 if use_sim_time else self.get_clock().now().nanoseconds
        self._next_index = 0
        self.finished = False
        # On the wall clock it is stopped by a signal, with the last tick's samples in flight: a
        # publisher destroyed then drops them (the recorder lacked the last 5 of most runs, and
        # the sweep waited its 5 s stall for them). In lockstep it ends with its trajectory.
        self.acknowledge_on_exit = not use_sim_time
        self._publisher = self.create_publisher(Reference, REFERENCE_TOPIC, REFERENCE_QOS)
        self._extend(self._origin_ns)
        # A wall-clock timer reading the node's clock (sim or wall): it keeps extending the
        # horizon whatever the speed of sim time, and does not depend on /clock timers waking.
        self._timer = self.create_timer(
            _TICK, self._on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.get_logger().info(
            f"{values['waveform']} reference, amplitude {values['amplitude']} m, offset "
            f"{values['offset']} m, {rate:g} samples/s, {lookahead:g} s ahead"
            + (f", {duration:g} s" if duration > 0 else "")
        )

    def _extend(self, now_ns: int) -> None:
        """Publish every sample up to ``now + lookahead`` (and not past the end)."""
        horizon = now_ns - self._origin_ns + self._lookahead_ns
        if self._end_ns is not None:
            horizon = min(horizon, self._end_ns)
        while self._next_index * self._period_ns <= horizon:
            t_ns = self._next_index * self._period_ns
            sample = self._trajectory.sample(t_ns * 1e-9)
            msg = Reference()
            stamp = self._origin_ns + t_ns
            set_stamp(msg.header.stamp, stamp)
            msg.position = sample.position
            msg.velocity = sample.velocity
            msg.acceleration = sample.acceleration
            self._publisher.publish(msg)
            self._next_index += 1

    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        self._extend(now_ns)
        if (
            self._end_ns is not None
            and now_ns - self._origin_ns > self._end_ns
            and not self.finished
        ):
            self.finished = True  # run_node stops the node
            self.get_logger().info("trajectory complete; exiting")

    def destroy_node(self) -> None:
        """Log (and write, with ``stats_file``) how many samples were published; tear down."""
        self.get_logger().info(f"reference_generator done: published {self._next_index} samples")
        write_stats_file(self, {"samples": self._next_index})
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``reference_generator`` executable."""
    return run_node(ReferenceGeneratorNode, args)
