"""Files of example-robot-data: the PyPI wheel ships them under the installed
``cmeel.prefix/share/example-robot-data/robots/`` but no Python loader."""

from __future__ import annotations

import sysconfig
from pathlib import Path

from robots.errors import RobotError


def erd_root() -> Path:
    candidates = []
    for key in ("purelib", "platlib"):
        candidates.append(Path(sysconfig.get_paths()[key]) / "cmeel.prefix/share/example-robot-data/robots")
    try:
        import cmeel

        candidates.append(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix/share/example-robot-data/robots")
    except ImportError:
        pass
    for c in candidates:
        if c.is_dir():
            return c
    raise RobotError(
        "example-robot-data is not installed (looked for cmeel.prefix/share/example-robot-data/robots); "
        "pip install example-robot-data"
    )


def erd_file(relative: str) -> Path:
    path = erd_root() / relative
    if not path.is_file():
        raise RobotError(f"example-robot-data file missing: {path}")
    return path
