"""Start and stop the suite's nodes as separate processes (for tests, benchmarks and runs).

ROS-free: an executable is found the way ``ros2 run`` finds it, ``<prefix>/lib/<package>/<exe>``
on ``AMENT_PREFIX_PATH``, and started with ``--ros-args``. Stopping sends SIGINT (the node
finishes cleanly) and kills it if it does not exit in time, so no process outlives its owner.
"""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO


class ExecutableNotFoundError(FileNotFoundError):
    """No prefix on AMENT_PREFIX_PATH has the executable."""


def find_executable(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>`` for the first prefix that has it."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        candidate = Path(prefix, "lib", package, executable)
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    msg = (
        f"no executable {executable!r} of package {package!r} on AMENT_PREFIX_PATH "
        "(is the workspace built and env.sh sourced?)"
    )
    raise ExecutableNotFoundError(msg)


def find_share(package: str) -> Path:
    """``<prefix>/share/<package>`` for the first prefix on AMENT_PREFIX_PATH that has it."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and Path(prefix, "share", package, "package.xml").is_file():
            return Path(prefix, "share", package)
    msg = f"package {package!r} is not on AMENT_PREFIX_PATH"
    raise ExecutableNotFoundError(msg)


FASTDDS_PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"  # Fast DDS 2.x (Jazzy)


def middleware_environment() -> dict[str, str]:
    """The suite's Fast DDS profile for a child process, unless the user chose one.

    ``share/dea_interfaces/config/fastdds_profile.xml`` (why: the file's comment); empty if the
    variable is set already or the package is not on AMENT_PREFIX_PATH.
    """
    if FASTDDS_PROFILE_VARIABLE in os.environ:
        return {}
    try:
        profile = find_share("dea_interfaces") / "config" / "fastdds_profile.xml"
    except ExecutableNotFoundError:
        return {}
    return {FASTDDS_PROFILE_VARIABLE: str(profile)} if profile.is_file() else {}


PUBLICATION_MODE_VARIABLE = "RMW_FASTRTPS_PUBLICATION_MODE"


def realtime_environment(realtime_priority: int) -> dict[str, str]:
    """Asynchronous DDS publication for a wall-clock loop under SCHED_FIFO, unless user-chosen.

    Jazzy's default is synchronous: the write is sent, and may block, in the publishing thread.
    Measured here (docs/realtime.md), 1 kHz with the recorder under FIFO: 99.92-100.00 % of
    commands within one period against 99.33-99.48 % synchronous, in three pairs of runs; on
    the default scheduler it did worse (46-48 % against 54-80 %, the sending thread competing
    for the cores), and lockstep no better, so only under FIFO. Empty otherwise.
    """
    if realtime_priority <= 0 or PUBLICATION_MODE_VARIABLE in os.environ:
        return {}
    return {PUBLICATION_MODE_VARIABLE: "ASYNCHRONOUS"}


def ros_arguments(
    parameters: Mapping[str, object], params_file: Path | Sequence[Path] | None = None
) -> list[str]:
    """``--ros-args`` with a ``--params-file`` per file, then ``-p name:=value`` per parameter.

    Values are YAML literals. A later file, and a ``-p``, override what came before them.
    """
    args = ["--ros-args"]
    files = [params_file] if isinstance(params_file, Path) else list(params_file or ())
    for path in files:
        args += ["--params-file", str(path)]
    for name, value in parameters.items():
        literal = ("true" if value else "false") if isinstance(value, bool) else str(value)
        args += ["-p", f"{name}:={literal}"]
    return args


class NodeProcess:
    """One node in its own process, its output to a log file."""

    def __init__(
        self,
        package: str,
        executable: str,
        parameters: Mapping[str, object] | None = None,
        *,
        log_path: Path,
        env: Mapping[str, str] | None = None,
        params_file: Path | Sequence[Path] | None = None,
        launcher: Sequence[str] = (),
        arguments: Sequence[str] = (),
    ) -> None:
        """Start ``executable`` of ``package`` with ``parameters``; output goes to ``log_path``.

        ``arguments``: the executable's own, before its ``--ros-args``.

        ``launcher``: a command the node is started under, e.g. ``ip netns exec rig`` (another
        network namespace: another host to DDS). It must hand the node this environment and
        execute it in its place (so that signals reach the node), as ``ip netns exec`` does.
        """
        self.name = executable
        self.log_path = log_path
        command = [
            *launcher,
            str(find_executable(package, executable)),
            *arguments,
            *ros_arguments(parameters or {}, params_file),
        ]
        self._log: IO[bytes] = log_path.open("wb")
        self._process = subprocess.Popen(
            command,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env={**os.environ, **middleware_environment(), **(env or {})},
        )

    @property
    def pid(self) -> int:
        """The process id."""
        return self._process.pid

    @property
    def returncode(self) -> int | None:
        """Exit status, or None while running."""
        return self._process.poll()

    def wait(self, timeout: float) -> int:
        """Wait for the process to exit on its own; raises subprocess.TimeoutExpired."""
        return self._process.wait(timeout)

    def interrupt(self) -> None:
        """SIGINT without waiting (stop several processes at once, then :meth:`stop` each)."""
        if self._process.poll() is None:
            self._process.send_signal(signal.SIGINT)

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT, then SIGKILL after ``timeout`` s; returns the exit status."""
        if self._process.poll() is None:
            self._process.send_signal(signal.SIGINT)
            try:
                self._process.wait(timeout)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._log.close()
        return self._process.returncode

    def kill(self) -> None:
        """SIGKILL at once (a crash, as far as the others can tell)."""
        self._process.kill()
        self._process.wait()

    def output(self) -> str:
        """What the process printed so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(encoding="utf-8", errors="replace")

    def __enter__(self) -> NodeProcess:
        """Use as a context manager that stops the process on exit."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Stop the process."""
        self.stop()
