"""Point the ROS wheels' exported CMake files at this interpreter.

The ros-jazzy-* wheels are built in a manylinux container and their exported CMake files name
that container's Python (``/opt/python/cp311-cp311/...``, ``cp312-cp312``, ... for each CPython
the wheels are built for). CMake then refuses to configure any package that uses rosidl's Python
generator ("includes non-existent path"). This rewrites those two paths, in
``<venv>/share/**/*.cmake``, to this interpreter's include directory and to numpy's, whichever
build's paths a file names. Idempotent: a file already rewritten has nothing left to match.

A file is replaced, never written in place: an installer may hardlink a venv's files to its
cache (uv does), and an in-place write would rewrite the cache's copy, and so every other venv's,
to this venv's paths.
"""

from __future__ import annotations

import os
import re
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

# the manylinux image's interpreters: /opt/python/cp312-cp312/ (and cp313t-cp313t/, free-threaded)
_BUILD_ROOT = r"/opt/python/cp3\d+t?-cp3\d+t?"
BUILD_NUMPY_INCLUDE = re.compile(
    _BUILD_ROOT + r"/lib/python3\.\d+t?/site-packages/numpy/_core/include"
)
BUILD_PYTHON_INCLUDE = re.compile(_BUILD_ROOT + r"/include/python3\.\d+t?")


def replace_file(path: Path, text: str) -> None:
    """``path`` becomes a new file holding ``text``, with its mode (a link to it keeps the old)."""
    fd, scratch = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(text)
        os.chmod(scratch, path.stat().st_mode & 0o7777)
        os.replace(scratch, path)
    except BaseException:
        Path(scratch).unlink(missing_ok=True)
        raise


def main() -> int:
    """Rewrite the build machine's paths under ``sys.prefix/share``; print how many files."""
    # numpy's first: its path starts with the build's prefix too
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
            # a replacement template: only a backslash means anything in it
            new_text = old.sub(new.replace("\\", "\\\\"), new_text)
        if new_text != text:
            replace_file(path, new_text)
            changed += 1
    print(f"patch_wheel_cmake: rewrote {changed} CMake file(s) under {sys.prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main())
