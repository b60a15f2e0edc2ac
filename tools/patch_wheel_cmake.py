"""Point the ROS wheels' exported CMake files at this interpreter.

The ros-jazzy-* wheels are built in a manylinux container and their exported CMake files name
that container's Python (``/opt/python/cp311-cp311/...``). CMake then refuses to configure any
package that uses rosidl's Python generator ("includes non-existent path"). This rewrites those
two prefixes, in ``<venv>/share/**/*.cmake``, to this interpreter's include directory and to
numpy's. Idempotent: a file already rewritten has nothing left to match.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy as np

BUILD_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main() -> int:
    """Rewrite the build machine's paths under ``sys.prefix/share``; print how many files."""
    replacements = {
        BUILD_NUMPY_INCLUDE: np.get_include(),
        BUILD_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    for new in replacements.values():
        if not Path(new).is_dir():
            print(f"patch_wheel_cmake: {new} does not exist", file=sys.stderr)
            return 1
    changed = 0
    for path in Path(sys.prefix, "share").rglob("*.cmake"):
        text = path.read_text(encoding="utf-8")
        new_text = text
        for old, new in replacements.items():
            new_text = new_text.replace(old, new)
        if new_text != text:
            path.write_text(new_text, encoding="utf-8")
            changed += 1
    print(f"patch_wheel_cmake: rewrote {changed} CMake file(s) under {sys.prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main())
