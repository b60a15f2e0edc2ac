"""``ros2 run dea_plant_sim plant_sim``: the paper's DEA (eq. 15, Table 1) as a ROS node.

Subscribes ``dea/voltage_command``, publishes ``dea/displacement`` (the laser's reading, with the
stamp of the instant it was taken): the same topics as the hardware driver, so either can be
run under the same controller. The node only ticks :class:`~dea_plant_sim.plant.DeaPlant`, under
the run's :class:`~dea_plant_sim.disturbances.Disturbances` (a push, an e-stop, sensor dropouts;
none by default): a silent sample is neither taken nor published, and the plant runs on under
the command in force (in lockstep, without waiting for an answer); under the e-stop the plant
gets 0 V whatever the command (on the wall clock from the first tick in it, and
``dea/applied_voltage`` says so).

Timing, parameter ``mode``:

``realtime``
    A sample every 1/``sample_rate`` s of wall-clock time. A command takes effect at the
    instant it arrives (the plant is advanced to that instant under the previous voltage first)
    if it is fresh: the answer to one of this node's samples of the last ``command_max_age`` s
    (:class:`~dea_interfaces.command_freshness.CommandGate`, the hardware driver's rule); any
    other is dropped and counted by reason. With no fresh command for ``command_timeout`` s the
    output falls to 0 V (the driver's command watchdog), so the same kill test runs against the
    simulation and the rig. Every change of the applied voltage is published on
    ``dea/applied_voltage``, as the driver does.
``lockstep``
    Deterministic and as fast as the loop can go. The node owns sim time: it publishes the
    sample for t_k = k / sample_rate (and ``/clock``, every ``clock_period`` of sim time), then
    advances to t_{k+1} only when the command answering t_k (carrying its stamp) arrives. An
    unanswered sample is re-sent every ``resend_period`` s of wall-clock time, so nodes may
    start in any order. Every other node of a lockstep run sets ``use_sim_time:=true``.
"""

from __future__ import annotations

import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg

from dea_interfaces.actuator_run import RunWindow
from dea_interfaces.command_freshness import (
    DROP_REASONS,
    CommandGate,
    CommandVerdict,
    CommandWatchdog,
)
from dea_interfaces.contract import (
    APPLIED_VOLTAGE_TOPIC,
    DISPLACEMENT_TOPIC,
    VOLTAGE_COMMAND_TOPIC,
    set_stamp,
    stamp_to_ns,
)
from dea_interfaces.loop_timing import LoopTiming
from dea_interfaces.msg import Displacement, VoltageCommand
from dea_interfaces.node_runtime import declare_parameters, run_node, write_stats_file
from dea_interfaces.qos import LATEST_QOS, LOOP_QOS
from dea_plant_sim.disturbances import Disturbances
from dea_plant_sim.plant_sim_settings import PARAMETERS, PlantSimSettings, make_plant


class PlantSimNode(Node):
    """Ticks the simulated DEA and exchanges samples and commands with the controller."""

    def __init__(self) -> None:
        """Declare and validate the parameters and start sampling; ValueError if they are bad."""
        super().__init__("plant_sim")
        value = declare_parameters(self, PARAMETERS)
        settings = PlantSimSettings.from_parameters(
            value, use_sim_time=bool(self.get_parameter("use_sim_time").value)
        )
        self._mode = settings.mode
        self._plant = make_plant(value)
        self._disturbances = Disturbances.from_parameters(value)
        self.silent_samples = 0  # dropouts: samples not taken
        self._lockstep_voltage = self._plant.min_voltage  # V, the last answer's (lockstep)
        self._frame_id = settings.frame_id
        self._run = RunWindow.from_parameters(value)
        self.finished = False  # run_node stops the node once it is set
        # on the wall clock, a starved subscriber may not have the last samples yet at exit
        self.acknowledge_on_exit = self._mode == "realtime"
        self._period_ns = settings.period_ns
        self._clock_every = settings.clock_every
        self._voltage = self._plant.min_voltage  # the amplifier's output, V (realtime)
        self._commanded = self._plant.min_voltage  # the command in force, V (realtime)
        # What the watchdog applies: 0 V, or the amplifier's lowest output if it cannot go as
        # low (DeaPlant refuses a negative min_voltage, so this is min_voltage itself)
        self._safe_voltage = max(0.0, self._plant.min_voltage)
        self._gate = CommandGate(round(settings.command_max_age * 1e9))
        self._watchdog = CommandWatchdog(round(settings.command_timeout * 1e9))
        self.stale_commands = 0  # lockstep: answers to no pending sample (duplicates, late)
        self.resends = 0  # lockstep samples sent again for want of an answer
        self.non_finite_commands = 0  # applied as the amplifier's lowest voltage
        self.applied_voltages = 0  # published on dea/applied_voltage (realtime)
        self._timing = LoopTiming(self._period_ns * 1e-9)
        self._displacement_pub = self.create_publisher(Displacement, DISPLACEMENT_TOPIC, LOOP_QOS)
        self._command_sub = self.create_subscription(
            VoltageCommand, VOLTAGE_COMMAND_TOPIC, self._on_command, LATEST_QOS
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self._mode == "lockstep":
            self._clock_pub = self.create_publisher(ClockMsg, "/clock", QoSProfile(depth=1))
            self._step = 0
            self._sample = Displacement()
            self._sent_at = 0.0
            self._resend_period = settings.resend_period
            self._started = False
            self.create_timer(
                settings.resend_period / 2.0, self._resend_if_unanswered, clock=steady
            )
            self._start_when_subscribed()
        else:
            self._applied_pub = self.create_publisher(
                VoltageCommand, APPLIED_VOLTAGE_TOPIC, LOOP_QOS
            )
            self._plant_time_ns = self.get_clock().now().nanoseconds
            self.create_timer(self._period_ns * 1e-9, self._on_realtime_tick, clock=steady)
        self.get_logger().info(
            f"plant_sim up: {self._mode}, {settings.sample_rate:g} samples/s, amplifier "
            f"{self._plant.min_voltage:g}..{self._plant.max_voltage:g} V, sensor "
            f"{self._plant.sensor.resolution * 1e6:.3f} um/LSB"
        )

    def dropped_commands(self) -> dict[str, int]:
        """Commands dropped, ``total`` and by reason (the gate's verdicts).

        In lockstep every drop is ``stale``: an answer to a sample that is no longer pending.
        """
        if self._mode == "lockstep":
            drops = {r.value: 0 for r in DROP_REASONS}
            drops[CommandVerdict.STALE.value] = self.stale_commands
        else:
            drops = {r.value: self._gate.drops.get(r, 0) for r in DROP_REASONS}
        return {"total": sum(drops.values()), **drops}

    def destroy_node(self) -> None:
        """Log (and write, with ``stats_file``) what the run did, then tear down."""
        timing = self._timing.summary()
        dropped = self.dropped_commands()
        reasons = ", ".join(f"{r} {n}" for r, n in dropped.items() if r != "total")
        self.get_logger().info(
            f"plant_sim done: {self._plant.time:.3f} s simulated, {timing.sample_rate:.0f} "
            f"samples/s, latency median {timing.latency_median * 1e3:.3f} ms, p99 "
            f"{timing.latency_p99 * 1e3:.3f} ms, {timing.within_period:.2%} within one period, "
            f"longest gap between samples {timing.longest_sample_gap * 1e3:.1f} ms; "
            f"{dropped['total']} dropped commands ({reasons}), {self.resends} re-sent samples, "
            f"{self.non_finite_commands} non-finite commands, "
            f"{self._watchdog.expirations} command timeouts, {self.silent_samples} silent samples"
        )
        stats = {
            "mode": self._mode,
            "simulated_time": self._plant.time,
            "dropped_commands": dropped,
            "command_timeouts": self._watchdog.expirations,
            # when the last accepted command ran out: its sample's stamp + command_timeout (ns,
            # the plant's clock; None if none was accepted)
            "command_runs_out_ns": self._watchdog.runs_out_ns,
            "resent_samples": self.resends,
            "non_finite_commands": self.non_finite_commands,
            "applied_voltages": self.applied_voltages,  # none in lockstep
            "silent_samples": self.silent_samples,
            **timing.as_dict(),
        }
        write_stats_file(self, stats)
        super().destroy_node()

    def _make_sample(self, stamp_ns: int) -> Displacement:
        msg = Displacement()
        set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id = self._frame_id
        msg.position = self._plant.measure()
        # the e-stop in force at the sample is what the plant applies over the step after it
        msg.output_stopped = self._disturbances.stopped_at(self._plant.time)
        return msg

    # -- lockstep -----------------------------------------------------------------------------

    def _step_plant(self, voltage: float, dt: float) -> None:
        """The plant over ``dt`` s under ``voltage``, pushed as the run says at its start."""
        self._plant.external_force = self._disturbances.force_at(self._plant.time)
        self._plant.step(voltage, dt)

    def _step_lockstep(self, voltage: float) -> None:
        """One sample period under the answer ``voltage``, or the safe 0 V under the e-stop."""
        if self._disturbances.stopped_at(self._plant.time):
            voltage = self._safe_voltage
        self._step_plant(voltage, self._period_ns * 1e-9)

    def _publish_lockstep_sample(self) -> None:
        stamp_ns = self._step * self._period_ns
        # a silent sample is not taken: the plant runs on under the last answer
        while not self._run.is_over(stamp_ns) and self._disturbances.silent_at(stamp_ns * 1e-9):
            self._step_lockstep(self._lockstep_voltage)
            self.silent_samples += 1
            self._step += 1
            stamp_ns = self._step * self._period_ns
        if self._run.is_over(stamp_ns):
            self._finish()
            return
        self._sample = self._make_sample(stamp_ns)
        self._send_lockstep_sample()

    def _send_lockstep_sample(self, *, resend: bool = False) -> None:
        # The sample first: it is the loop's critical path; the controller takes dt and time
        # from the sample's stamp, not from its clock. A re-sent sample re-sends the clock too:
        # a node that missed it (late discovery) may be what the loop is waiting for.
        # sent from the instant before the publish, as the ping-pong measures its floor: a
        # publish that blocks, or a preemption right after it, is the loop's latency too
        self._sent_at = time.monotonic()
        self._timing.sent(self._step * self._period_ns, self._sent_at)
        self._displacement_pub.publish(self._sample)
        if resend or self._step % self._clock_every == 0:
            clock = ClockMsg()
            clock.clock = self._sample.header.stamp
            self._clock_pub.publish(clock)

    def _subscribed(self) -> bool:
        # Matched endpoints, not the graph's count: a subscriber the graph shows may not be
        # matched with our publisher yet, and would miss the first samples. And a controller's
        # commands must be able to reach us: discovery is not symmetric in time.
        return self._run.may_start(
            self._displacement_pub.get_subscription_count(),
            self._command_sub.get_publisher_count(),
        )

    def _start_when_subscribed(self) -> None:
        if not self._started and self._subscribed():
            self._started = True
            self._publish_lockstep_sample()

    def _resend_if_unanswered(self) -> None:
        if self.finished:
            return
        if not self._started:
            self._start_when_subscribed()
        elif time.monotonic() - self._sent_at >= self._resend_period:
            self.resends += 1
            self._send_lockstep_sample(resend=True)

    # -- realtime -----------------------------------------------------------------------------

    def _advance_to(self, now_ns: int) -> None:
        if now_ns > self._plant_time_ns:
            self._step_plant(self._voltage, (now_ns - self._plant_time_ns) * 1e-9)
            self._plant_time_ns = now_ns

    def _on_realtime_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if not self._subscribed():
            self._plant_time_ns = now_ns  # the plant rests at 0 V until the loop starts
            return
        if self._run.is_over(now_ns):
            self._finish()
            return
        self._enforce_watchdog(now_ns)
        self._update_output(now_ns)  # the e-stop begins or ends between commands
        self._advance_to(now_ns)
        if self._disturbances.silent_at(self._plant.time):
            self.silent_samples += 1
            return
        sample = self._make_sample(now_ns)
        self._gate.published(now_ns)
        self._timing.sent(now_ns, time.monotonic())  # before the publish (lockstep says why)
        self._displacement_pub.publish(sample)

    def _enforce_watchdog(self, now_ns: int) -> None:
        """0 V if no fresh command came for command_timeout (or none yet) before ``now_ns``."""
        if self._watchdog.expired(now_ns):
            # The output falls at the instant the timeout ran out, not when this is called: a
            # tick can come late (a busy machine, a publish that blocked), and a rig's device
            # watchdog runs on a timer of its own.
            runs_out = self._watchdog.runs_out_ns or 0  # 0: never fed
            fall_ns = max(self._plant_time_ns, runs_out)
            self._apply(self._safe_voltage, min(fall_ns, now_ns))

    def _apply(self, voltage: float, now_ns: int) -> None:
        """``voltage`` (finite) commanded from ``now_ns`` on (see :meth:`_update_output`)."""
        self._commanded = voltage
        self._update_output(now_ns)

    def _update_output(self, now_ns: int) -> None:
        """The amplifier's output from ``now_ns`` on: the command, or 0 V under the e-stop.

        A change is published on applied_voltage.
        """
        plant_time = self._plant.time + (now_ns - self._plant_time_ns) * 1e-9
        stopped = self._disturbances.stopped_at(plant_time)
        voltage = self._safe_voltage if stopped else self._commanded
        # what the amplifier outputs (the plant would clip it the same way): a command beyond
        # the range changes nothing once the output is at the end of it
        output = min(max(voltage, self._plant.min_voltage), self._plant.max_voltage)
        if output == self._voltage:
            return
        self._advance_to(now_ns)  # the old voltage up to this instant
        self._voltage = output
        msg = VoltageCommand()
        set_stamp(msg.header.stamp, now_ns)
        msg.voltage = output
        self._applied_pub.publish(msg)
        self.applied_voltages += 1

    # -- both ---------------------------------------------------------------------------------

    def _finish(self) -> None:
        if not self.finished:
            self.finished = True
            self.get_logger().info("duration reached; exiting")

    def _on_command(self, msg: VoltageCommand) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self._timing.answered(stamp_ns, time.monotonic())
        voltage = msg.voltage
        if not math.isfinite(voltage):
            self.non_finite_commands += 1
            voltage = self._plant.min_voltage
        if self._mode == "lockstep":
            if self.finished or stamp_ns != self._step * self._period_ns:
                self.stale_commands += 1  # a duplicate answer to a re-sent sample
                return
            self._lockstep_voltage = voltage
            self._step_lockstep(voltage)
            self._step += 1
            self._publish_lockstep_sample()
            return
        now_ns = self.get_clock().now().nanoseconds
        if self._gate.check(stamp_ns, now_ns) is not CommandVerdict.FRESH:
            return  # counted by the gate; a dropped command neither acts nor feeds the watchdog
        self._enforce_watchdog(now_ns)  # the timeout may have run out since the last tick
        # the timeout runs from the sample the command answers, as on the rig (SafetyLayer)
        self._watchdog.feed(stamp_ns)
        self._apply(voltage, now_ns)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``plant_sim`` executable."""
    return run_node(PlantSimNode, args)
