"""Which commit a result comes from: recorded in every bag and summary of a sweep."""

from __future__ import annotations

import subprocess
from pathlib import Path


def git_commit(directory: Path) -> str:
    """The commit checked out in ``directory`` (``+dirty`` with local changes), or ``unknown``."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(directory), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(directory), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")
