"""Parameters: refused at start-up with a reason, changed at run time only when valid."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter

from dea_controller.experiments.processes import NodeProcess, find_executable, ros_arguments
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_interfaces.node_runtime import NodeStartError, declare_executor

from .harness import env_for, new_domain_id, ros_side

pytestmark = pytest.mark.no_loop  # nodes started, refused or changed: no loop runs

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("package", "executable", "parameters", "reason"),
    [
        (
            "dea_controller",
            "pbsmc_controller",
            {"kp": -1.0},
            "pbsmc_controller: kp must be > 0 N/m, got -1.0",
        ),
        ("dea_controller", "pbsmc_controller", {"lambda_": 0.0}, "lambda_ must be > 0 s, got 0.0"),
        ("dea_controller", "pid_controller", {"ki": -5.0}, "ki must be >= 0 N/(m s), got -5.0"),
        ("dea_controller", "pid_controller", {"reference_lead": -1e-3}, "reference_lead must be"),
        ("dea_controller", "pbsmc_controller", {"reference_lead": 0.5}, "reference_lead must be"),
        ("dea_controller", "open_loop_controller", {"k": 0.0}, "k must be > 0"),
        ("dea_controller", "reference_generator", {"waveform": "square"}, "waveform must be"),
        ("dea_controller", "reference_generator", {"frequency": -1.0}, "frequency must be"),
        ("dea_plant_sim", "plant_sim", {"mode": "fast"}, "mode must be one of"),
        ("dea_plant_sim", "plant_sim", {"sample_rate": 0.0}, "sample_rate must be"),
        ("dea_plant_sim", "plant_sim", {"m": -1.3}, "m must be > 0"),
        ("dea_plant_sim", "plant_sim", {"max_voltage": -5.0}, "max_voltage must be > 0 V"),
        (
            "dea_plant_sim",
            "plant_sim",
            {"realtime_priority": 150},
            "realtime_priority must be in [0, 99]",
        ),
        ("dea_controller", "pbsmc_controller", {"kp": 80}, "kp"),  # an int for a float
        ("dea_plant_sim", "plant_sim", {"clock_period": "inf"}, "clock_period must be"),
        ("dea_controller", "reference_generator", {"duration": "inf"}, "duration must be"),
        (
            "dea_controller",
            "pid_controller",
            {"realtime_priority": -1},
            "realtime_priority must be in [0, 99]",
        ),
        (
            "dea_controller",
            "reference_generator",
            {"realtime_priority": 100},
            "realtime_priority must be in [0, 99]",
        ),
        ("dea_plant_sim", "plant_sim", {"duration": -1.0}, "duration must be >= 0"),
        (
            "dea_plant_sim",
            "plant_sim",
            {"dropout_every": 0.01, "dropout_length": 0.02},
            "dropout_length must be shorter",
        ),
        ("dea_controller", "recorder", {"chunk_period": 0.0}, "chunk_period must be > 0 s"),
        ("dea_controller", "recorder", {"niceness": 25}, "niceness must be in [0, 19]"),
        ("dea_controller", "recorder", {"custom_data": ["novalue"]}, "must be key=value"),
        ("dea_controller", "recorder", {"queue_depth": 0}, "queue_depth must be >= 1, got 0"),
        ("dea_plant_sim", "plant_sim", {"executor": "fast"}, "executor must be one of"),
        ("dea_controller", "recorder", {"executor": "multi"}, "executor must be one of"),
        ("dea_controller", "recorder", {"message_executor": "x"}, "message_executor must be"),
        ("dea_hardware", "hardware_driver", {"executor": "events_only"}, "executor must be one"),
        ("dea_hardware", "hardware_driver", {"exit_ack_timeout": -1.0}, "exit_ack_timeout must"),
        ("dea_plant_sim", "plant_sim", {"exit_ack_timeout": "inf"}, "exit_ack_timeout must be"),
    ],
)
def test_bad_start_up_parameters_are_refused_with_a_reason(
    package: str, executable: str, parameters: dict[str, object], reason: str
) -> None:
    """The node exits with status 2 and prints why, instead of running with nonsense."""
    result = subprocess.run(
        [str(find_executable(package, executable)), *ros_arguments(parameters)],
        capture_output=True,
        text=True,
        timeout=30,
        env={**__import__("os").environ, **env_for(new_domain_id())},
        check=False,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert reason in result.stderr


def double(name: str, value: float) -> Parameter:
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )


def test_gains_change_at_run_time_only_when_valid(tmp_path: Path) -> None:
    """set_parameters on a running pbsmc_controller: kp = -1 refused (reason), kp = 80 taken;
    max_voltage lowered to 2 kV taken too, the law's bound lowered to the amplifier's force
    there below F, and the log says so."""
    domain = new_domain_id()
    with ros_side(domain) as side:
        node = NodeProcess(
            "dea_controller",
            "pbsmc_controller",
            {},
            log_path=tmp_path / "c.log",
            env=env_for(domain),
        )
        try:
            setter = side.node.create_client(SetParameters, "/pbsmc_controller/set_parameters")
            getter = side.node.create_client(GetParameters, "/pbsmc_controller/get_parameters")
            assert setter.wait_for_service(timeout_sec=30.0)
            assert getter.wait_for_service(timeout_sec=30.0)

            def call(client, request):  # type: ignore[no-untyped-def]
                future = client.call_async(request)
                done = __import__("threading").Event()
                future.add_done_callback(lambda _: done.set())
                assert done.wait(10.0)
                return future.result()

            refused = call(setter, SetParameters.Request(parameters=[double("kp", -1.0)]))
            assert not refused.results[0].successful
            assert "pbsmc_controller: kp must be > 0 N/m, got -1.0" in refused.results[0].reason
            accepted = call(setter, SetParameters.Request(parameters=[double("kp", 80.0)]))
            assert accepted.results[0].successful, accepted.results[0].reason
            values = call(getter, GetParameters.Request(names=["kp", "ki"]))
            # kp changed; ki still the default
            assert [v.double_value for v in values.values] == [80.0, DEFAULT_PBSMC_GAINS.ki]
            lowered = call(setter, SetParameters.Request(parameters=[double("max_voltage", 2e3)]))
            assert lowered.results[0].successful, lowered.results[0].reason
        finally:
            node.stop()
    assert "parameters changed: kp=80.0" in node.output()
    assert (
        f"force_bound {DEFAULT_PBSMC_GAINS.force_bound:g} N is more than the amplifier delivers "
        "at max_voltage 2000 V" in node.output()
    )


def test_ros2_run_stand_in_resolves_executables_and_explains_the_rest() -> None:
    """`ros2 run` starts the installed executable; a `ros2 bag` verb or option the stand-in
    does not map, and other verbs, say what to do instead (play, info and record: test_play)."""
    ros2 = str(REPO / "tools" / "bin" / "ros2")
    run = subprocess.run(
        [ros2, "run", "dea_controller", "pbsmc_controller", "--ros-args", "-p", "kd:=-1.0"],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert run.returncode == 2
    assert "kd must be > 0 N s/m, got -1.0" in run.stderr  # the node itself ran and refused
    topic = subprocess.run([ros2, "topic", "list"], capture_output=True, text=True, check=False)
    assert topic.returncode == 2
    assert "only 'ros2 run'" in topic.stderr
    missing = subprocess.run(
        [ros2, "run", "dea_controller", "no_such_node"], capture_output=True, text=True, check=False
    )
    assert missing.returncode == 1
    assert "has no executable 'no_such_node'" in missing.stderr
    for verb, said in (
        (["bag", "reindex"], "ros2 bag reindex: not available"),
        (["bag", "record", "--compression-mode", "file"], "not known to the stand-in"),
        (["bag", "record", "-s", "sqlite3"], "writes mcap only"),
    ):
        refused = subprocess.run([ros2, *verb], capture_output=True, text=True, check=False)
        assert refused.returncode == 2, verb
        assert said in refused.stderr, (verb, refused.stderr)


def test_a_node_with_a_guard_condition_defaults_to_single_threaded_and_is_refused_events() -> None:
    """rclpy's EventsExecutor raises on guard conditions at its first spin: refused at start."""
    context = Context()
    rclpy.init(context=context, domain_id=new_domain_id())
    try:
        plain = Node("plain", context=context)
        assert declare_executor(plain) == "events"
        guarded = Node("guarded", context=context)
        guarded.create_guard_condition(lambda: None)
        assert declare_executor(guarded) == "single_threaded"
        refused = Node(
            "refused",
            context=context,
            parameter_overrides=[RosParameter("executor", value="events")],
        )
        refused.create_guard_condition(lambda: None)
        with pytest.raises(NodeStartError, match="guard condition"):
            declare_executor(refused)
    finally:
        rclpy.try_shutdown(context=context)
