"""``ros2 run dea_hardware hardware_driver``: the rig in place of ``plant_sim``, same topics.

Subscribes ``dea/voltage_command`` and publishes ``dea/displacement`` with the types, QoS and
stamp meaning of the simulated plant (the stamp is the ROS time the sample arrived), so the
reference generator, controllers and recorder cannot tell the two apart. It adds:

- ``dea/applied_voltage`` (``dea_interfaces/VoltageCommand``): the voltage of every command frame
  sent to the device, after the safety layer and the DAC's quantisation, stamped when sent
  (with ``wait_for_subscribers``, from the run's start: the 0 V frames before it are not);
- ``/diagnostics``: link state, sample rate, frames dropped by reason, faults, counters;
- ``output_stopped`` on every sample taken while a latched fault holds the output at 0 V (the
  emergency stop, a sensor or internal fault): the controllers rest on such samples and restart
  their law after the reset, instead of winding it up against the stopped output;
- the emergency stop: the services ``~/emergency_stop`` and ``~/reset`` (``std_srvs/Trigger``)
  and the topic ``dea/emergency_stop`` (``std_msgs/Bool``, ``true`` stops; only the service
  resets).

A managed (lifecycle) node: *configure* opens the device link and starts the I/O thread, which
sends 0 V with the output disabled; *activate* applies the controller's commands through the
safety layer; *deactivate*, *cleanup* and *shutdown* send 0 V with the output disabled before
they return, and so does SIGINT/SIGTERM. With ``autostart`` (the default, so that it runs like
``plant_sim``) it configures and activates itself; ``autostart:=false`` waits for a lifecycle
manager (``ros2 lifecycle set /hardware_driver configure``). A link that breaks while
configured is 0 V at once and is reopened every ``reconnect_period``; the node keeps running.
A transition that is not valid in the current state is refused (``success: false``), never
fatal.

Only fresh commands act: a ``dea/voltage_command`` whose stamp is not one of the samples this
node published within ``safety.command_max_age`` (a replayed bag, a stale or foreign publisher)
is dropped, counted by reason in ``/diagnostics`` (``dropped_commands <reason>``), and never
feeds the command watchdog (:mod:`dea_interfaces.command_freshness`).

No silent death: an exception anywhere in the node's own code (the I/O thread, a callback) is
the latched fault ``INTERNAL_ERROR``: 0 V at once, then the lifecycle's ErrorProcessing path
(the node ends unconfigured, the link released with 0 V sent), an ERROR in ``/diagnostics``
naming the exception; the process stays up to say so, and ``~/reset`` clears the latch.
"""

from __future__ import annotations

import contextlib
import functools
import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from dea_hardware.device_io import DeviceIoThread
from dea_hardware.driver import DeviceClock, DriverSnapshot, Exchange, HardwareDriver
from dea_hardware.driver_diagnostics import (
    DIAGNOSTICS_TOPIC,
    DriverReport,
    closed_snapshot,
    fault_names,
    status_array,
    status_level,
    status_values,
)
from dea_hardware.error_processing import ErrorProcessing
from dea_hardware.gil_free_publisher import GilFreePublisher
from dea_hardware.internal_error_guard import error_return, failed_response, guarded
from dea_hardware.lifecycle_refusal import refuse_invalid_transitions, trigger
from dea_hardware.links import LinkError
from dea_hardware.outbox import Outbox
from dea_hardware.safety import LATCHED, SafetyLayer
from dea_hardware.settings import DRIVER_PARAMETERS, DriverSettings
from dea_interfaces.actuator_run import RunWindow
from dea_interfaces.command_freshness import CommandGate, CommandVerdict, validate_max_age
from dea_interfaces.contract import (
    APPLIED_VOLTAGE_TOPIC,
    DISPLACEMENT_TOPIC,
    EMERGENCY_STOP_TOPIC,
    VOLTAGE_COMMAND_TOPIC,
    set_stamp,
    stamp_to_ns,
)
from dea_interfaces.loop_timing import LoopTiming
from dea_interfaces.msg import Displacement, VoltageCommand
from dea_interfaces.node_runtime import (
    NodeStartError,
    declare_parameters,
    exit_ack_timeout,
    run_node,
    write_stats_file,
)
from dea_interfaces.qos import LATEST_QOS, LOOP_QOS

NODE_NAME = "hardware_driver"
PARAMETERS = DRIVER_PARAMETERS


class HardwareDriverNode(LifecycleNode):
    """The device link behind the loop's topics, through the safety layer."""

    def __init__(self) -> None:
        """Declare and validate the parameters; configure and activate with ``autostart``."""
        super().__init__(NODE_NAME)
        value = declare_parameters(self, PARAMETERS)
        self.settings = DriverSettings.from_parameters(value)
        self._period = 1.0 / float(value["sample_rate"])
        self._reconnect_period = float(value["reconnect_period"])
        status_period = float(value["status_period"])
        self._run = RunWindow.from_parameters(value)
        limits = self.settings.safety
        try:
            validate_max_age(limits.command_max_age, self._period, limits.command_timeout)
        except ValueError as error:
            raise ValueError(f"safety.{error}") from None
        self._frame_id = str(value["frame_id"])
        # Shared by the threads without a lock: single references (a bool, a str, the driver),
        # each written by one thread only (finished: the I/O thread; _state and _driver: the
        # executor) and read whole by the other; everything else they share has its lock.
        self.finished = False  # run_node stops the node once it is set
        self.acknowledge_on_exit = True  # a wall-clock loop: let the recorder have the end
        self._device_clock = DeviceClock()
        self._timing = LoopTiming(self._period)
        self._timing_lock = threading.Lock()
        # the safety layer outlives configure/cleanup: an emergency stop stays latched
        self._safety = SafetyLayer(self.settings.safety)
        self._driver: HardwareDriver | None = None
        self._state = "unconfigured"
        self._io: DeviceIoThread | None = None
        self._status_samples = 0
        self._status_time = time.monotonic()
        # Written by the I/O thread (published), read by the executor (commands): its lock.
        self._gate = CommandGate(round(limits.command_max_age * 1e9))
        self._gate_lock = threading.Lock()
        self._errors = ErrorProcessing(self, lambda: self._state)
        refuse_invalid_transitions(self, lambda: self._state)

        # the I/O thread never publishes itself: a DDS write can block it (see outbox.py), and
        # nothing here writes holding the GIL, which would stop the I/O thread as surely
        self._displacement_out = GilFreePublisher(
            self.create_publisher(Displacement, DISPLACEMENT_TOPIC, LOOP_QOS)
        )
        self._applied_out = GilFreePublisher(
            self.create_publisher(VoltageCommand, APPLIED_VOLTAGE_TOPIC, LOOP_QOS)
        )
        self._outbox = Outbox(name="publisher")
        self._applied_published = 0  # written by the outbox's thread only
        self._diagnostics_out = GilFreePublisher(
            self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        )
        self._command_sub = self.create_subscription(
            VoltageCommand, VOLTAGE_COMMAND_TOPIC, self._on_command, LATEST_QOS
        )
        self.create_subscription(Bool, EMERGENCY_STOP_TOPIC, self._on_stop_topic, 10)
        self.create_service(Trigger, "~/emergency_stop", self._on_emergency_stop)
        self.create_service(Trigger, "~/reset", self._on_reset)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(status_period, self._publish_diagnostics, clock=steady)
        self.get_logger().info(
            f"hardware_driver up: {self.settings.device}, output 0..{limits.max_voltage:g} V, "
            f"slew {limits.slew_rate:g} V/s, command timeout {limits.command_timeout * 1e3:g} ms, "
            f"commands older than {limits.command_max_age * 1e3:g} ms dropped"
        )
        if bool(value["autostart"]):
            for transition in (self.trigger_configure, self.trigger_activate):
                if trigger(self, transition, self._state) != TransitionCallbackReturn.SUCCESS:
                    self._stop_io()
                    msg = f"autostart failed in state {self._state}: see the log above"
                    raise NodeStartError(msg)

    # -- lifecycle ----------------------------------------------------------------------------

    @guarded("configure", error_return)
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the device link and start exchanging frames (output disabled)."""
        del state
        try:
            link = self.settings.open_link()
        except LinkError as error:
            self.get_logger().error(f"configure: {error}")
            return TransitionCallbackReturn.FAILURE
        self._driver = HardwareDriver(link, self.settings.scaling, self._safety, self._period)
        self._io = DeviceIoThread(
            self._driver,
            open_link=self.settings.open_link,
            reconnect_period=self._reconnect_period,
            on_exchange=self._on_exchange,
            on_link_lost=self._link_lost,
            on_error=lambda error, driver: self._internal_error(
                "the device I/O thread", error, driver
            ),
            logger=self.get_logger(),
            device=self.settings.device,
        )
        self._state = "inactive"
        self.get_logger().info(f"configured: {self.settings.device} open, output disabled")
        return TransitionCallbackReturn.SUCCESS

    @guarded("activate", error_return)
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Apply the controller's commands, through the safety layer."""
        del state
        if self._driver is None:
            return TransitionCallbackReturn.FAILURE
        self._reset_gate()  # only answers to samples published from now on
        self._driver.enable()
        self._state = "active"
        self.get_logger().info("active: output enabled (0 V until a command and a sample)")
        return TransitionCallbackReturn.SUCCESS

    @guarded("deactivate", error_return)
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V, output disabled, before returning."""
        del state
        if self._errors.failing("deactivate"):
            return TransitionCallbackReturn.ERROR  # on_error releases the device
        self._disable()
        self._state = "inactive"
        self.get_logger().info("inactive: 0 V, output disabled")
        return TransitionCallbackReturn.SUCCESS

    @guarded("cleanup", error_return)
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V, then stop the I/O thread and close the link."""
        del state
        if self._errors.failing("cleanup"):
            return TransitionCallbackReturn.ERROR  # on_error releases the device
        self._release()
        return TransitionCallbackReturn.SUCCESS

    @guarded("shutdown", error_return)
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V, then stop the I/O thread and close the link."""
        del state
        self._release()
        self._state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    @guarded("error processing", error_return)
    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V and release the device; back to unconfigured."""
        del state
        self._release()
        self._state = "unconfigured"
        self.get_logger().error("error processed: unconfigured, 0 V sent, link released")
        return TransitionCallbackReturn.SUCCESS

    def _internal_error(
        self, where: str, error: BaseException, driver: HardwareDriver | None = None
    ) -> None:
        """An exception in the node's own code (any thread): a fault, never a silent death.

        0 V latched at once (``INTERNAL_ERROR``, until ``~/reset``), then the ErrorProcessing
        path, scheduled on the executor (which owns the state machine): the node ends
        unconfigured with the link released. ``/diagnostics`` names the exception. The I/O
        thread passes its ``driver``: it may outlive the node's reference to it.
        """
        reason = f"{where}: {type(error).__name__}: {error}"
        self._errors.latch(reason)
        with contextlib.suppress(Exception):  # this must reach the trigger below
            driver = driver or self._driver
            if driver is not None:
                if driver.internal_error() is not None:
                    self._publish_applied(0.0)
            else:
                self._safety.internal_error()  # no I/O thread: the executor's alone
        with contextlib.suppress(Exception):
            trace = "".join(traceback.format_exception(error))
            self.get_logger().error(f"INTERNAL ERROR in {reason}; 0 V until ~/reset\n{trace}")
        self._errors.schedule()

    def destroy_node(self) -> None:
        """0 V and release the device (SIGINT, SIGTERM, end of ``duration``), then tear down."""
        self._release()
        with self._timing_lock:
            timing = self._timing.summary()
        with self._gate_lock:
            accepted = self._gate.accepted
            dropped = ", ".join(f"{v.value} {n}" for v, n in self._gate.drops.items()) or "none"
        self.get_logger().info(
            f"hardware_driver done: {timing.samples} samples published, {timing.sample_rate:.0f}"
            f" samples/s, latency median {timing.latency_median * 1e3:.3f} ms, p99 "
            f"{timing.latency_p99 * 1e3:.3f} ms, longest gap between samples "
            f"{timing.longest_sample_gap * 1e3:.1f} ms; commands: {accepted} accepted, dropped: "
            f"{dropped}"
        )
        self._outbox.close()  # what the release published goes out before the node is gone
        # the release's 0 V waits for its readers' acknowledgement as run_node's exit waits for
        # the rest (which came before the release): a publisher destroyed with it in flight
        # drops it
        if self.context.ok() and not self._applied_out.publisher.wait_for_all_acked(
            exit_ack_timeout(self)
        ):
            self.get_logger().warning(
                "the release's 0 V was not acknowledged: a reader may lack it"
            )
        stats = {
            "mode": "hardware",
            "resent_samples": 0,
            "applied_voltages": self._applied_published,
            **timing.as_dict(),
        }
        write_stats_file(self, stats)
        super().destroy_node()

    def _reset_gate(self) -> None:
        with self._gate_lock:
            self._gate.reset()

    def _disable(self) -> None:
        self._reset_gate()  # an answer to a sample of before is never fresh again
        if self._driver is not None:
            self._publish_applied(self._driver.disable())

    def _stop_io(self) -> None:
        if self._io is not None:
            self._io.stop()
        self._io = None

    def _release(self) -> None:
        """0 V with the output disabled, then stop exchanging and close the link."""
        driver = self._driver
        if driver is None:
            return
        self._stop_io()  # first: then nothing but the executor uses the safety layer
        self._driver = None
        self._reset_gate()
        self._publish_applied(driver.disable())
        driver.close_link()
        self._state = "unconfigured"
        self.get_logger().info(f"released {self.settings.device}: 0 V sent, link closed")

    # -- the device's side --------------------------------------------------------------------

    def _link_lost(self, error: LinkError) -> None:
        self._publish_applied(0.0)
        self.get_logger().error(f"device link lost, holding 0 V: {error}")

    def _on_exchange(self, exchange: Exchange) -> None:
        reading = exchange.reading
        if reading is not None and self._publishing():
            # stamped with the instant the device took it, on the ROS clock
            arrival_ns = self.get_clock().now().nanoseconds
            now_ns = self._device_clock.stamp(reading.device_time_ns, arrival_ns, reading.session)
            if self._run.is_over(now_ns):
                if not self.finished:
                    self.get_logger().info("duration reached; exiting")
                self.finished = True
            else:
                msg = Displacement()
                set_stamp(msg.header.stamp, now_ns)
                msg.header.frame_id = self._frame_id
                msg.position = reading.position
                # latched off (e-stop, sensor or internal fault): the controllers rest on it
                msg.output_stopped = bool(exchange.faults & LATCHED)
                with self._gate_lock:  # before it is out: its answer may come at once
                    self._gate.published(now_ns)
                self._outbox.put(functools.partial(self._displacement_out.publish, msg))
                with self._timing_lock:
                    self._timing.sent(now_ns, time.monotonic())
        # a run held for its readers has not begun: its 0 V frames would reach a recorder's
        # bag or not by the luck of discovery (a fault's or a stop's 0 V is always published)
        if exchange.applied_voltage is not None and not self._run.held:
            self._publish_applied(exchange.applied_voltage)

    def _publishing(self) -> bool:
        """Active, and (with ``wait_for_subscribers``) the loop's other ends matched."""
        if self._state != "active" or self.finished:
            return False
        return self._run.may_start(
            self._displacement_out.publisher.get_subscription_count(),
            self._command_sub.get_publisher_count(),
        )

    def _publish_applied(self, voltage: float) -> None:
        # stamped now, published by the outbox's thread (after the samples put before it)
        msg = VoltageCommand()
        set_stamp(msg.header.stamp, self.get_clock().now().nanoseconds)
        msg.voltage = voltage
        self._outbox.put(functools.partial(self._send_applied, msg))

    def _send_applied(self, msg: VoltageCommand) -> None:
        """On the outbox's thread: publish, and count it (for the stats file)."""
        self._applied_out.publish(msg)
        self._applied_published += 1

    # -- the controller's side ----------------------------------------------------------------

    @guarded("the voltage command callback")
    def _on_command(self, msg: VoltageCommand) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        now_ns = self.get_clock().now().nanoseconds
        with self._gate_lock:
            verdict = self._gate.check(stamp, now_ns)
        if verdict is not CommandVerdict.FRESH:
            return  # counted by the gate; it never reaches the watchdog
        with self._timing_lock:
            self._timing.answered(stamp, time.monotonic())
        driver = self._driver
        if driver is None:
            return
        try:
            # the stamp is the instant the device took the sample (a fresh one is in the past)
            sent = driver.command(msg.voltage, (now_ns - stamp) * 1e-9)
        except LinkError as error:
            self._link_lost(error)  # the I/O thread reopens it
            return
        if sent is not None:
            self._publish_applied(sent)

    def _emergency_stop(self, source: str) -> None:
        if self._driver is not None:
            sent = self._driver.emergency_stop()
            if sent is not None:
                self._publish_applied(sent)
        else:
            self._safety.emergency_stop()
        self.get_logger().warning(f"EMERGENCY STOP ({source}): 0 V until ~/reset")

    @guarded("the emergency stop topic")
    def _on_stop_topic(self, msg: Bool) -> None:
        if msg.data:
            self._emergency_stop(EMERGENCY_STOP_TOPIC)

    @guarded("the emergency stop service", failed_response)
    def _on_emergency_stop(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        del request
        self._emergency_stop("service")
        response.success = True
        response.message = "output latched at 0 V until ~/reset"
        return response

    @guarded("the reset service", failed_response)
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        driver = self._driver
        if driver is not None:
            active = driver.reset()
        else:
            self._safety.reset()  # no I/O thread: the executor's alone
            active = self._safety.faults(time.monotonic())
        self._errors.clear()
        self.get_logger().info(f"reset: latched faults cleared; active: {fault_names(active)}")
        response.success = True
        response.message = f"latched faults cleared; still active: {fault_names(active)}"
        return response

    # -- diagnostics --------------------------------------------------------------------------

    def _snapshot(self) -> tuple[str, DriverSnapshot]:
        """The link's state and the driver's counters, each read under the lock of its writer."""
        driver = self._driver
        if driver is not None:
            return "up" if not (snap := driver.snapshot()).link_down else "down", snap
        return "closed", closed_snapshot(self._safety)

    @guarded("the diagnostics timer")
    def _publish_diagnostics(self) -> None:
        link, snap = self._snapshot()
        with self._gate_lock:
            dropped_commands = dict(self._gate.drops)
            accepted = self._gate.accepted
        error = self._errors.reason
        now = time.monotonic()
        elapsed = now - self._status_time
        rate = (snap.counts.samples - self._status_samples) / elapsed if elapsed > 0 else 0.0
        self._status_samples, self._status_time = snap.counts.samples, now
        report = DriverReport(
            state=self._state,
            link=link,
            device=self.settings.device,
            sample_rate=rate,
            commands_accepted=accepted,
            dropped_commands=dropped_commands,
            publish_dropped=self._outbox.dropped,
            internal_error=error,
        )
        self._publish_status(*status_level(report, snap), status_values(report, snap))

    def _publish_status(self, level: bytes, message: str, values: dict[str, str]) -> None:
        self._diagnostics_out.publish(
            status_array(
                self.get_fully_qualified_name().lstrip("/"),
                self.settings.device,
                level,
                message,
                values,
                self.get_clock().now(),
            )
        )


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``hardware_driver`` executable."""
    return run_node(HardwareDriverNode, args)
