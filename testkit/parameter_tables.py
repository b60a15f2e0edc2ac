"""Write the parameter and QoS tables of docs/topics-and-parameters.md from their declarations.

Each node's table comes from the :class:`~dea_interfaces.parameters.ParameterSpec` tuples the
node declares (name, type, default, unit, range, read-only, description), and the QoS table
from :mod:`dea_interfaces.qos`. In the document, each table sits between two markers::

    <!-- generated: NAME (python tools/parameter_docs.py) -->
    ...
    <!-- end generated: NAME -->

and everything outside them is written by hand. ``python tools/parameter_docs.py`` rewrites
the tables in place; ``--check`` exits 1, printing the difference, if the file is not what the
declarations give (``test/test_parameter_docs.py`` runs it).
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from rclpy.qos import QoSProfile

from dea_controller.analysis.live_view_node import PARAMETERS as LIVE_VIEW
from dea_controller.analysis.tracking_monitor_node import PARAMETERS as TRACKING_MONITOR
from dea_controller.loop.law_builders import OpenLoopBuilder, PbsmcBuilder, PidBuilder
from dea_controller.nodes.controller_node import COMMON_PARAMETERS
from dea_controller.nodes.reference_generator_node import PARAMETERS as REFERENCE_GENERATOR
from dea_controller.recording.recorder_parameters import PARAMETERS as RECORDER
from dea_hardware.settings import DRIVER_PARAMETERS
from dea_interfaces import qos
from dea_interfaces.parameters import EXECUTOR, EXIT_ACK_TIMEOUT, ParameterSpec
from dea_plant_sim.plant_sim_settings import PARAMETERS as PLANT_SIM

DOC = Path(__file__).resolve().parents[1] / "docs" / "topics-and-parameters.md"
COMMAND = "python tools/parameter_docs.py"
_BLOCK = re.compile(
    r"(<!-- generated: (?P<name>[\w-]+) \(.*?\) -->\n)(?P<body>.*?)"
    r"(<!-- end generated: (?P=name) -->)",
    re.DOTALL,
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _default(value: object) -> str:
    if isinstance(value, str):
        return f"`{value}`" if value else '""'
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def parameter_table(specs: Iterable[ParameterSpec]) -> str:
    """A Markdown table of ``specs``, one row each, in declaration order."""
    rows = [
        "| parameter | type | default | unit | allowed | read-only | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    rows += [
        f"| `{s.name}` | {s.type_name} | {_default(s.default)} | {_cell(s.unit)} "
        f"| {_cell(s.constraint)} | {'yes' if s.read_only else 'no'} | {_cell(s.description)} |"
        for s in specs
    ]
    return "\n".join(rows) + "\n"


def _policy(value: object) -> str:
    return str(getattr(value, "name", value)).lower()


def qos_table() -> str:
    """The suite's QoS profiles (:mod:`dea_interfaces.qos`), one row each."""
    profiles = {name: value for name, value in vars(qos).items() if isinstance(value, QoSProfile)}
    rows = [
        "| profile | reliability | durability | history | depth |",
        "|---|---|---|---|---|",
    ]
    rows += [
        f"| `{name}` | {_policy(p.reliability)} | {_policy(p.durability)} | "
        f"{_policy(p.history)} | {p.depth:,} |"
        for name, p in profiles.items()
    ]
    return "\n".join(rows) + "\n"


_EVERY_NODE = (EXECUTOR, EXIT_ACK_TIMEOUT)
_CONTROLLER = (*COMMON_PARAMETERS, *_EVERY_NODE)
# each node's parameters by its name (the YAML files' keys), those of run_node included
NODE_PARAMETERS: dict[str, tuple[ParameterSpec, ...]] = {
    "plant_sim": (*PLANT_SIM, *_EVERY_NODE),
    "reference_generator": (*REFERENCE_GENERATOR, *_EVERY_NODE),
    "pbsmc_controller": (*_CONTROLLER, *PbsmcBuilder.parameters),
    "pid_controller": (*_CONTROLLER, *PidBuilder.parameters),
    "open_loop_controller": (*_CONTROLLER, *OpenLoopBuilder.parameters),
    "tracking_monitor": (*TRACKING_MONITOR, *_EVERY_NODE),
    "live_view": (*LIVE_VIEW, *_EVERY_NODE),
    "recorder": (*RECORDER, *_EVERY_NODE),
    "hardware_driver": (*DRIVER_PARAMETERS, *_EVERY_NODE),
}
TABLES: dict[str, Callable[[], str]] = {
    "qos": qos_table,
    "every-node": lambda: parameter_table(_EVERY_NODE),
    "plant_sim": lambda: parameter_table(PLANT_SIM),
    "reference_generator": lambda: parameter_table(REFERENCE_GENERATOR),
    "controllers": lambda: parameter_table(COMMON_PARAMETERS),
    "pbsmc_controller": lambda: parameter_table(PbsmcBuilder.parameters),
    "pid_controller": lambda: parameter_table(PidBuilder.parameters),
    "open_loop_controller": lambda: parameter_table(OpenLoopBuilder.parameters),
    "tracking_monitor": lambda: parameter_table(TRACKING_MONITOR),
    "live_view": lambda: parameter_table(LIVE_VIEW),
    "recorder": lambda: parameter_table(RECORDER),
    "hardware_driver": lambda: parameter_table(DRIVER_PARAMETERS),
}


def generate(text: str) -> str:
    """``text`` with every generated block rewritten; ValueError for a missing or unknown one."""
    found: list[str] = []

    def replace(match: re.Match[str]) -> str:
        name = match["name"]
        if name not in TABLES:
            msg = f"unknown generated block {name!r} (known: {', '.join(TABLES)})"
            raise ValueError(msg)
        found.append(name)
        return match.group(1) + TABLES[name]() + match.group(4)

    result = _BLOCK.sub(replace, text)
    missing = [name for name in TABLES if name not in found]
    if missing:
        msg = f"{DOC.name} lacks the generated blocks {', '.join(missing)}"
        raise ValueError(msg)
    return result


def main(argv: list[str] | None = None) -> int:
    """Rewrite the document's tables, or with ``--check`` say whether they are current."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if stale")
    args = parser.parse_args(argv)
    current = DOC.read_text(encoding="utf-8")
    wanted = generate(current)
    if not args.check:
        DOC.write_text(wanted, encoding="utf-8")
        return 0
    if current == wanted:
        return 0
    diff = difflib.unified_diff(
        current.splitlines(keepends=True),
        wanted.splitlines(keepends=True),
        f"{DOC.name} (committed)",
        f"{DOC.name} (from the declarations)",
    )
    sys.stdout.writelines(diff)
    print(f"\n{DOC.name} is not what the declarations give: run `{COMMAND}`", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
