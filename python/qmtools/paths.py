"""Where things are: the source tree (QM_SOURCE_DIR, else the checkout holding this package)
and the build (QM_BUILD_DIR, else <source>/build).

The generated LCM Python types (package `qm`) live in <build>/python, one per build directory, so
they cannot be installed with qmtools. ctest and `./qm` put <build>/python on PYTHONPATH; a tool
given --build-dir calls use_build_dir(), the one place in qm that edits sys.path.
"""

import os
import sys
from pathlib import Path

SOURCE_DIR = Path(os.environ.get("QM_SOURCE_DIR") or Path(__file__).resolve().parents[2])


def build_dir():
    """The build directory: $QM_BUILD_DIR, else <source>/build."""
    return Path(os.environ.get("QM_BUILD_DIR") or SOURCE_DIR / "build")


def use_build_dir(path=None):
    """Makes `path` (default: build_dir()) the build that tools and the supervisor's launch files
    use: sets QM_BUILD_DIR and QM_SOURCE_DIR (expanded in launch files) for this process and its
    children, and puts <build>/python first on sys.path so that `import qm` finds its generated
    types. Returns the resolved build directory."""
    b = Path(path if path is not None else build_dir()).resolve()
    os.environ["QM_BUILD_DIR"] = str(b)
    os.environ.setdefault("QM_SOURCE_DIR", str(SOURCE_DIR))
    py = str(b / "python")
    if py in sys.path:
        sys.path.remove(py)
    sys.path.insert(0, py)
    return b
