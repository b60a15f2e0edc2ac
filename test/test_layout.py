"""The layout's promises: which package and folder may import which, and what a core needs.

The test kit (``testkit/``: the rig test kit and the benchmarks' results writer) is outside the
product: no package imports it, and the tests and benchmarks import it by name, never by path.

Read from the source (``ast``), so a new import that breaks the direction fails here whether or
not a test happens to execute it; and checked once by importing, in a fresh interpreter where
the libraries a controller must not need cannot be imported at all.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
TESTKIT = REPO / "testkit"
PACKAGES = ("dea_interfaces", "dea_plant_sim", "dea_hardware", "dea_controller")

# The packages below a package, which it may import (itself aside).
PACKAGE_MAY_IMPORT = {
    "dea_interfaces": set(),
    "dea_plant_sim": {"dea_interfaces"},
    "dea_hardware": {"dea_interfaces", "dea_plant_sim"},
    "dea_controller": {"dea_interfaces", "dea_plant_sim"},
}
# Inside dea_controller: the folders each folder may import (itself aside).
FOLDER_MAY_IMPORT = {
    "laws": set(),
    "loop": {"laws"},
    "nodes": {"laws", "loop"},
    "recording": set(),
    "analysis": {"laws", "loop", "recording"},
    "experiments": {"laws", "loop", "recording", "analysis"},
}
# Modules that are node adapters or start nodes: everything else in these packages is ROS-free.
ROS_MODULES = {
    "dea_interfaces": {"node_runtime", "qos"},
    "dea_plant_sim": {"plant_sim_node"},
    "dea_hardware": {
        "hardware_driver_node",
        "gil_free_publisher",
        "driver_diagnostics",
        "internal_error_guard",
        "lifecycle_refusal",
        "error_processing",
    },
    # the sweep's monitor reads the recorder's /diagnostics; play publishes a bag, with the
    # recorder's conversions between rclpy and bag QoS
    "dea_controller": {
        "nodes",
        "recording.recorder_node",
        "recording.parameter_reads",
        "recording.play_node",
        "recording.ros_conversions",
        "analysis.tracking_monitor_node",
        "analysis.live_view_node",
        "experiments.run_monitor",
    },
}
ROS_LIBRARIES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "diagnostic_msgs", "std_msgs"}
# The test kit's modules that start or are nodes (the reliability experiments listen over DDS):
# the rest is ROS-free, for the unit tests of the packages' cores.
KIT_ROS_MODULES = {"rigkit.reliability", "parameter_tables"}  # rclpy QoS profiles, tabled


def _modules(package: str) -> list[tuple[str, Path]]:
    root = SRC / package / package
    return [
        (".".join(path.relative_to(root).with_suffix("").parts), path)
        for path in sorted(root.rglob("*.py"))
    ]


def _kit_modules() -> list[tuple[str, Path]]:
    return [
        (".".join(path.relative_to(TESTKIT).with_suffix("").parts).removesuffix(".__init__"), path)
        for path in sorted(TESTKIT.rglob("*.py"))
    ]


def _kit_tops() -> set[str]:
    """The names the test kit is imported by (its packages and top-level modules)."""
    return {module.split(".")[0] for module, _ in _kit_modules()}


def _imports(path: Path) -> set[str]:
    """The absolute module names ``path`` imports, at any depth of the file."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_packages_below_it(package: str) -> None:
    wrong = {
        f"{module}: {name}"
        for module, path in _modules(package)
        for name in _imports(path)
        if (top := name.split(".")[0]) in PACKAGES
        and top != package
        and top not in PACKAGE_MAY_IMPORT[package]
    }
    assert not wrong, sorted(wrong)


def test_inside_dea_controller_the_folders_import_one_way() -> None:
    assert {m.split(".")[0] for m, _ in _modules("dea_controller") if "." in m} == set(
        FOLDER_MAY_IMPORT
    )
    wrong = set()
    for module, path in _modules("dea_controller"):
        if "." not in module:
            continue
        folder = module.split(".")[0]
        for name in _imports(path):
            parts = name.split(".")
            if (
                parts[0] == "dea_controller"
                and len(parts) > 1
                and parts[1] not in {folder, *FOLDER_MAY_IMPORT[folder]}
            ):
                wrong.add(f"{module}: {name}")
    assert not wrong, sorted(wrong)


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_parses_and_declares_every_package_of_the_suite_it_imports(
    package: str,
) -> None:
    manifest = ET.parse(SRC / package / "package.xml").getroot()
    declared = {e.text for tag in ("depend", "exec_depend") for e in manifest.iter(tag)}
    imported = {
        top
        for _, path in _modules(package)
        for name in _imports(path)
        if (top := name.split(".")[0]) in PACKAGES and top != package
    }
    assert imported <= declared, imported - declared
    assert manifest.findtext("description")


@pytest.mark.parametrize("package", PACKAGES)
def test_only_the_node_modules_import_ros(package: str) -> None:
    allowed = ROS_MODULES[package]
    wrong = {
        f"{module}: {name}"
        for module, path in _modules(package)
        if not any(module == a or module.startswith(f"{a}.") for a in allowed)
        for name in _imports(path)
        if name.split(".")[0] in ROS_LIBRARIES or name.startswith("dea_interfaces.msg")
    }
    assert not wrong, sorted(wrong)


@pytest.mark.parametrize("package", PACKAGES)
def test_no_package_imports_the_test_kit(package: str) -> None:
    """The kit is not installed (colcon builds only src/): a product module needing it would
    work in a workspace shell and fail on a rig."""
    kit = _kit_tops()
    assert "rigkit" in kit
    wrong = {
        f"{module}: {name}"
        for module, path in _modules(package)
        for name in _imports(path)
        if name.split(".")[0] in kit
    }
    assert not wrong, sorted(wrong)


def test_the_test_kit_is_no_package_colcon_builds() -> None:
    assert not list(TESTKIT.rglob("package.xml"))
    assert not list(TESTKIT.rglob("setup.py"))
    assert not (SRC / "rigkit").exists()


def test_the_test_kit_imports_ros_only_in_its_node_modules() -> None:
    assert {module for module, _ in _kit_modules()} >= KIT_ROS_MODULES
    wrong = {
        f"{module}: {name}"
        for module, path in _kit_modules()
        if module not in KIT_ROS_MODULES
        for name in _imports(path)
        if name.split(".")[0] in ROS_LIBRARIES
        or name.startswith("dea_interfaces.msg")
        or name.startswith("dea_controller.experiments.run_monitor")
    }
    assert not wrong, sorted(wrong)


def _loads_by_path_or_edits_sys_path(path: Path) -> list[str]:
    """Where ``path`` loads a module from a file path, or changes the import path."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Attribute) and node.attr in {
            "spec_from_file_location",
            "SourceFileLoader",
        }:
            found.append(f"{path.name}:{node.lineno}: {node.attr}")
        elif (
            isinstance(node, ast.Attribute)
            and node.attr == "path"
            and isinstance(node.value, ast.Name)
            and node.value.id == "sys"
        ):
            found.append(f"{path.name}:{node.lineno}: sys.path")
    return found


def test_tests_and_benchmarks_import_by_name_not_by_path() -> None:
    """One mechanism puts the kit on the import path (env.sh); none of its own per file."""
    files = sorted((REPO / "test").rglob("*.py")) + sorted((REPO / "bench").glob("*.py"))
    files += sorted(TESTKIT.rglob("*.py"))
    wrong = [hit for path in files for hit in _loads_by_path_or_edits_sys_path(path)]
    assert not wrong, wrong


def _run_python(code: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter; fails the test with its stderr if it fails."""
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return done


_BLOCKED = ("matplotlib", "rosbags", "mcap", "dea_hardware")
_IMPORT_THE_LOOP = f"""
import importlib, pkgutil, sys

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {_BLOCKED!r}:
            raise ImportError(f"{{name}} is not installed here")
        return None

sys.meta_path.insert(0, Refuse())
import dea_controller
for folder in ("laws", "loop", "nodes"):
    package = importlib.import_module(f"dea_controller.{{folder}}")
    for info in pkgutil.iter_modules(package.__path__, f"{{package.__name__}}."):
        importlib.import_module(info.name)
print("imported", sorted(m for m in sys.modules if m.startswith("dea_controller.")))
"""


def test_the_loop_and_its_nodes_import_without_matplotlib_rosbags_mcap_or_the_driver() -> None:
    """The controllers install and run without the analysis' and the recording's libraries."""
    done = _run_python(_IMPORT_THE_LOOP)
    assert "dea_controller.nodes.pbsmc_controller_node" in done.stdout


_IMPORT_THE_NODES = """
import importlib, pkgutil, sys

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "numba":
            raise ImportError(f"{name} is not installed here")
        return None

sys.meta_path.insert(0, Refuse())
import dea_controller.nodes
names = [info.name for info in pkgutil.iter_modules(dea_controller.nodes.__path__,
                                                     "dea_controller.nodes.")]
names += ["dea_plant_sim.plant_sim_node", "dea_hardware.hardware_driver_node",
          "dea_controller.recording.recorder_node", "dea_controller.recording.play_node"]
for name in names:
    importlib.import_module(name)
print(len(names))
"""


def test_the_nodes_import_without_numba() -> None:
    """No node imports the batched simulation's compiler (numba: a dependency of the offline
    searches only, and some 0.4 s of import that every node start would pay)."""
    done = _run_python(_IMPORT_THE_NODES)
    assert int(done.stdout) >= 8


_IMPORT_EVERYTHING = """
import importlib, os, pkgutil, signal, sys, threading

before = (dict(os.environ), threading.active_count(), signal.getsignal(signal.SIGINT), os.getcwd())
imported = []
for top in {packages!r}:
    package = importlib.import_module(top)
    for info in pkgutil.walk_packages(package.__path__, f"{{top}}."):
        importlib.import_module(info.name)
        imported.append(info.name)
after = (dict(os.environ), threading.active_count(), signal.getsignal(signal.SIGINT), os.getcwd())
changed = [name for name, a, b in zip(("environ", "threads", "SIGINT", "cwd"), before, after)
           if a != b]
print(len(imported), changed)
"""


def test_importing_every_module_changes_nothing_in_the_process() -> None:
    """No environment variable, thread, signal handler or working directory is touched."""
    done = _run_python(_IMPORT_EVERYTHING.format(packages=PACKAGES))
    count, changed = done.stdout.split(" ", 1)
    assert int(count) > 60
    assert changed.strip() == "[]"
