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
import math
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lifecycle_msgs.srv import ChangeState
from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from dea_hardware.driver import (
    DeviceClock,
    DriverCounts,
    DriverSnapshot,
    Exchange,
    HardwareDriver,
)
from dea_hardware.gil_free_publisher import GilFreePublisher
from dea_hardware.links import LinkError
from dea_hardware.outbox import Outbox
from dea_hardware.safety import LATCHED, Fault, SafetyLayer
from dea_hardware.settings import BACKENDS, DriverSettings, group_parameters
from dea_interfaces.actuator_run import RUN_PARAMETERS, RunWindow
from dea_interfaces.command_freshness import (
    DROP_REASONS,
    CommandGate,
    CommandVerdict,
    validate_max_age,
)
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
    REALTIME_PRIORITY_DESCRIPTION,
    REALTIME_PRIORITY_PARAMETER,
    STATS_FILE_PARAMETER,
    NodeStartError,
    declare_parameters,
    exit_ack_timeout,
    run_node,
    write_stats_file,
)
from dea_interfaces.parameters import ParameterSpec
from dea_interfaces.qos import LATEST_QOS, LOOP_QOS

NODE_NAME = "hardware_driver"
DIAGNOSTICS_TOPIC = "/diagnostics"
# faults that are the normal state of an idle loop (no controller yet), not an alarm
_IDLE = Fault.COMMAND_TIMEOUT
# the rcl error of a transition that the current state does not have ("Transition is not
# registered"): rclpy raises it out of the change_state service, which ends the process
RCLError = _rclpy.RCLError

Callback = TypeVar("Callback", bound=Callable[..., Any])

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("backend", "udp", f"device link: {' or '.join(BACKENDS)}", read_only=True),
    *(ParameterSpec(p.name, p.default, p.description, read_only=True) for p in group_parameters()),
    ParameterSpec(
        "sample_rate",
        1000.0,
        "Hz; the device's sample rate: without a sample for 1/sample_rate s the driver sends "
        "its (safe) output anyway",
        read_only=True,
    ),
    ParameterSpec(
        # short: a rebooted device's serial port comes back at the same path, and the loop
        # should resume within a second of it
        "reconnect_period",
        0.2,
        "s between attempts to reopen a broken link",
        read_only=True,
    ),
    ParameterSpec("frame_id", "dea_laser", "frame_id of the displacement samples", read_only=True),
    ParameterSpec("status_period", 0.5, "s between /diagnostics reports", read_only=True),
    ParameterSpec("autostart", True, "configure and activate at start (false: wait for a manager)"),
    *RUN_PARAMETERS,
    ParameterSpec(REALTIME_PRIORITY_PARAMETER, 0, REALTIME_PRIORITY_DESCRIPTION, read_only=True),
)


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0.0):
        msg = f"{name} must be positive, got {value}"
        raise ValueError(msg)
    return value


def _failed_response(args: tuple[Any, ...]) -> Any:  # noqa: ANN401 (any service's response)
    """A service's response (the callback's second argument) answering ``success: false``."""
    response = args[-1]
    response.success = False
    if hasattr(response, "message"):
        response.message = "internal error: 0 V; see /diagnostics"
    return response


def _no_value(args: tuple[Any, ...]) -> None:
    del args


def _error_return(args: tuple[Any, ...]) -> TransitionCallbackReturn:
    del args
    return TransitionCallbackReturn.ERROR


def _guarded(
    where: str, fallback: Callable[[tuple[Any, ...]], Any] = _no_value
) -> Callable[[Callback], Callback]:
    """A method of the node whose exception is a fault (``INTERNAL_ERROR``), not a death.

    rclpy lets an exception out of a callback end the executor's spin, and so the process,
    with the amplifier still at the last voltage sent until the device's watchdog: instead,
    0 V at once and the ErrorProcessing path (:meth:`HardwareDriverNode._internal_error`);
    the callback returns ``fallback(args)`` (a service answers ``success: false``).
    """

    def decorate(method: Callback) -> Callback:
        @functools.wraps(method)
        def guarded(self: HardwareDriverNode, *args: Any) -> Any:  # noqa: ANN401
            try:
                return method(self, *args)
            except Exception as error:  # any: that is the point
                self._internal_error(where, error)
                return fallback(args)

        return guarded  # type: ignore[return-value]

    return decorate


def fault_names(faults: Fault) -> str:
    """``A|B`` for a set of faults, ``none`` for none."""
    names = [f.name for f in Fault if f and f in faults and f.name]
    return "|".join(names) if names else "none"


_ERROR_POLL = 0.01  # s: how soon an internal error's transition runs on the executor


class HardwareDriverNode(LifecycleNode):
    """The device link behind the loop's topics, through the safety layer."""

    def __init__(self) -> None:
        """Declare and validate the parameters; configure and activate with ``autostart``."""
        super().__init__(NODE_NAME)
        value = declare_parameters(self, PARAMETERS)
        self.settings = DriverSettings.from_parameters(value)
        self._period = 1.0 / _positive("sample_rate", float(value["sample_rate"]))
        self._reconnect_period = _positive("reconnect_period", float(value["reconnect_period"]))
        status_period = _positive("status_period", float(value["status_period"]))
        self._run = RunWindow.from_parameters(value)
        limits = self.settings.safety
        try:
            validate_max_age(limits.command_max_age, self._period, limits.command_timeout)
        except ValueError as error:
            raise ValueError(f"safety.{error}") from None
        self._frame_id = str(value["frame_id"])
        self._stats_file = str(value[STATS_FILE_PARAMETER])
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
        self._io_thread: threading.Thread | None = None
        self._io_stop = threading.Event()
        self._status_samples = 0
        self._status_time = time.monotonic()
        # Written by the I/O thread (published), read by the executor (commands): its lock.
        self._gate = CommandGate(round(limits.command_max_age * 1e9))
        self._gate_lock = threading.Lock()
        self._error_lock = threading.Lock()
        self._error: str | None = None  # the last internal error, until ~/reset
        self._fail_next_transition = False  # the ErrorProcessing path after an internal error
        # The I/O thread cannot run a transition itself (the executor owns the state machine):
        # it sets this, and a steady timer runs the transition on the executor within
        # _ERROR_POLL s. Not a guard condition: rclpy's EventsExecutor, the nodes' executor,
        # refuses them. 0 V does not wait for it (internal_error applies it at once).
        self._error_scheduled = threading.Event()
        self._refuse_invalid_transitions()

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
        self.create_timer(_ERROR_POLL, self._run_scheduled_error, clock=steady)
        self.get_logger().info(
            f"hardware_driver up: {self.settings.device}, output 0..{limits.max_voltage:g} V, "
            f"slew {limits.slew_rate:g} V/s, command timeout {limits.command_timeout * 1e3:g} ms, "
            f"commands older than {limits.command_max_age * 1e3:g} ms dropped"
        )
        if bool(value["autostart"]):
            for transition in (self.trigger_configure, self.trigger_activate):
                if self._trigger(transition) != TransitionCallbackReturn.SUCCESS:
                    self._stop_io()
                    msg = f"autostart failed in state {self._state}: see the log above"
                    raise NodeStartError(msg)

    # -- lifecycle ----------------------------------------------------------------------------

    def _refuse_invalid_transitions(self) -> None:
        """Answer ``success: false`` to a transition the current state does not have.

        rclpy's change_state service raises ``RCLError: Transition is not registered`` out of
        the callback (``activate`` twice, as ``ros2 lifecycle set`` does), which ends the spin
        and the process.
        """
        service = self._service_change_state
        change_state = service.callback

        def refusing(
            request: ChangeState.Request, response: ChangeState.Response
        ) -> ChangeState.Response:
            try:
                return change_state(request, response)
            except RCLError as error:
                transition = request.transition
                self.get_logger().warning(
                    f"lifecycle transition {transition.id} {transition.label!r} refused in "
                    f"state {self._state}: {error}"
                )
                response.success = False
                return response

        service.callback = refusing

    def _trigger(
        self, transition: Callable[[], TransitionCallbackReturn]
    ) -> TransitionCallbackReturn | None:
        """A transition the node makes itself; None (logged) if the state does not have it."""
        try:
            return transition()
        except RCLError as error:
            self.get_logger().warning(f"transition refused in state {self._state}: {error}")
            return None

    def _failing_into_error_processing(self, transition: str) -> bool:
        """Whether this transition is the one scheduled after an internal error."""
        if not self._fail_next_transition:
            return False
        self._fail_next_transition = False
        self.get_logger().error(f"{transition}: an internal error; to ErrorProcessing")
        return True

    @_guarded("configure", _error_return)
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the device link and start exchanging frames (output disabled)."""
        del state
        try:
            link = self.settings.open_link()
        except LinkError as error:
            self.get_logger().error(f"configure: {error}")
            return TransitionCallbackReturn.FAILURE
        self._driver = HardwareDriver(link, self.settings.scaling, self._safety, self._period)
        self._io_stop.clear()
        self._io_thread = threading.Thread(target=self._io_loop, name="device_io", daemon=True)
        self._io_thread.start()
        self._state = "inactive"
        self.get_logger().info(f"configured: {self.settings.device} open, output disabled")
        return TransitionCallbackReturn.SUCCESS

    @_guarded("activate", _error_return)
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

    @_guarded("deactivate", _error_return)
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V, output disabled, before returning."""
        del state
        if self._failing_into_error_processing("deactivate"):
            return TransitionCallbackReturn.ERROR  # on_error releases the device
        self._disable()
        self._state = "inactive"
        self.get_logger().info("inactive: 0 V, output disabled")
        return TransitionCallbackReturn.SUCCESS

    @_guarded("cleanup", _error_return)
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V, then stop the I/O thread and close the link."""
        del state
        if self._failing_into_error_processing("cleanup"):
            return TransitionCallbackReturn.ERROR  # on_error releases the device
        self._release()
        return TransitionCallbackReturn.SUCCESS

    @_guarded("shutdown", _error_return)
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 V, then stop the I/O thread and close the link."""
        del state
        self._release()
        self._state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    @_guarded("error processing", _error_return)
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
        with self._error_lock:
            self._error = reason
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
        self._error_scheduled.set()

    def _run_scheduled_error(self) -> None:
        if self._error_scheduled.is_set():
            self._error_scheduled.clear()
            self._on_error_scheduled()

    def _on_error_scheduled(self) -> None:
        """On the executor: the transition whose callback fails, so that on_error runs."""
        try:
            if self._state == "active":
                transition = self.trigger_deactivate
            elif self._state == "inactive":
                transition = self.trigger_cleanup
            else:
                return  # unconfigured or finalized: no device held
            self._fail_next_transition = True
            self._trigger(transition)
        except Exception as error:  # the fault is latched already
            self._fail_next_transition = False
            self.get_logger().error(f"could not run ErrorProcessing: {error!r}")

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
        write_stats_file(self, self._stats_file, stats)
        super().destroy_node()

    def _reset_gate(self) -> None:
        with self._gate_lock:
            self._gate.reset()

    def _disable(self) -> None:
        self._reset_gate()  # an answer to a sample of before is never fresh again
        if self._driver is not None:
            self._publish_applied(self._driver.disable())

    def _stop_io(self) -> None:
        self._io_stop.set()
        if self._io_thread is not None and self._io_thread is not threading.current_thread():
            self._io_thread.join(timeout=5.0)
        self._io_thread = None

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

    def _io_loop(self) -> None:
        """The I/O thread: any exception ends it as a fault, never silently."""
        driver = self._driver
        if driver is None:
            return
        try:
            self._exchange_until_stopped(driver)
        except Exception as error:  # any: that is the point
            self._internal_error("the device I/O thread", error, driver)

    def _exchange_until_stopped(self, driver: HardwareDriver) -> None:
        """One exchange per sample period until stopped; a broken link is reopened."""
        while not self._io_stop.is_set() and self._driver is driver:
            if driver.link_down:
                self._reconnect(driver)
                continue
            try:
                exchange = driver.exchange()
            except LinkError as error:
                self._link_lost(error)
                continue
            self._on_exchange(exchange)

    def _link_lost(self, error: LinkError) -> None:
        self._publish_applied(0.0)
        self.get_logger().error(f"device link lost, holding 0 V: {error}")

    def _reconnect(self, driver: HardwareDriver) -> None:
        driver.close_link()
        if self._io_stop.wait(self._reconnect_period):
            return
        try:
            link = self.settings.open_link()
        except LinkError as error:
            self.get_logger().warning(f"device link still down: {error}", throttle_duration_sec=10)
            return
        driver.link_restored(link)
        self.get_logger().info(f"device link restored: {self.settings.device}")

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

    @_guarded("the voltage command callback")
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

    @_guarded("the emergency stop topic")
    def _on_stop_topic(self, msg: Bool) -> None:
        if msg.data:
            self._emergency_stop(EMERGENCY_STOP_TOPIC)

    @_guarded("the emergency stop service", _failed_response)
    def _on_emergency_stop(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        del request
        self._emergency_stop("service")
        response.success = True
        response.message = "output latched at 0 V until ~/reset"
        return response

    @_guarded("the reset service", _failed_response)
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        driver = self._driver
        if driver is not None:
            active = driver.reset()
        else:
            self._safety.reset()  # no I/O thread: the executor's alone
            active = self._safety.faults(time.monotonic())
        with self._error_lock:
            self._error = None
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
        # no driver, no I/O thread: the safety layer is the executor's alone
        safety = self._safety.counts
        return "closed", DriverSnapshot(
            counts=DriverCounts(),
            faults=self._safety.faults(time.monotonic()),
            faults_raised=dict(safety.faults_raised),
            non_finite_commands=safety.non_finite_commands,
            clipped_commands=safety.clipped_commands,
            bad_samples=safety.bad_samples,
            applied_voltage=0.0,
            link_down=False,
            drops={},
        )

    @_guarded("the diagnostics timer")
    def _publish_diagnostics(self) -> None:
        link, snap = self._snapshot()
        with self._gate_lock:
            dropped_commands = dict(self._gate.drops)
            accepted = self._gate.accepted
        with self._error_lock:
            error = self._error
        now = time.monotonic()
        counts = snap.counts
        elapsed = now - self._status_time
        rate = (counts.samples - self._status_samples) / elapsed if elapsed > 0 else 0.0
        self._status_samples, self._status_time = counts.samples, now
        drops, faults = snap.drops, snap.faults
        values = {
            "state": self._state,
            "link": link,
            "device": self.settings.device,
            "sample_rate": f"{rate:.1f}",
            "samples": str(counts.samples),
            "frames_sent": str(counts.frames_sent),
            "commands_accepted": str(accepted),
            "commands_received": str(counts.commands_received),
            "commands_ignored": str(counts.commands_ignored),
            "commands_coalesced": str(counts.commands_coalesced),
            "dropped_commands": str(sum(dropped_commands.values())),
            **{
                f"dropped_commands {reason.value}": str(dropped_commands.get(reason, 0))
                for reason in DROP_REASONS
            },
            "link_errors": str(counts.link_errors),
            "publish_dropped": str(self._outbox.dropped),  # the publisher stuck, queue full
            "device_reboots": str(counts.device_reboots),
            "host_sessions_renewed": str(counts.host_sessions_renewed),
            "applied_voltage": f"{snap.applied_voltage:.1f}",
            "faults": fault_names(faults),
            "internal_error": error or "none",
            "non_finite_commands": str(snap.non_finite_commands),
            "clipped_commands": str(snap.clipped_commands),
            "bad_samples": str(snap.bad_samples),
            "dropped": str(sum(drops.values())),
            **{f"dropped {reason.value}": str(n) for reason, n in drops.items()},
            **{f"raised {name}": str(n) for name, n in snap.faults_raised.items()},
        }
        alarms = faults & ~_IDLE
        if Fault.INTERNAL_ERROR in faults:
            level, message = DiagnosticStatus.ERROR, f"0 V until ~/reset: internal error in {error}"
        elif self._state == "active" and alarms:
            level, message = DiagnosticStatus.ERROR, f"0 V: {fault_names(alarms)}"
        elif link == "down":
            level, message = DiagnosticStatus.ERROR, "device link down"
        elif drops:
            level, message = DiagnosticStatus.WARN, f"{sum(drops.values())} frames dropped"
        else:
            level, message = DiagnosticStatus.OK, self._state
        self._publish_status(level, message, values)

    def _publish_status(self, level: bytes, message: str, values: dict[str, str]) -> None:
        status = DiagnosticStatus(
            level=level,
            name=self.get_fully_qualified_name().lstrip("/"),
            message=message,
            hardware_id=self.settings.device,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diagnostics_out.publish(array)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``hardware_driver`` executable."""
    return run_node(HardwareDriverNode, args)
