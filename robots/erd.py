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


def erd_robots() -> list[str]:
    """The robot folders of example-robot-data, by the name :func:`resolve_urdf` takes
    (``go1_description`` -> ``go1``, ``anymal_c_simple_description`` -> ``anymal_c``)."""
    names = []
    for folder in sorted(erd_root().iterdir()):
        if folder.is_dir() and folder.name.endswith("_description") and any(folder.rglob("*.urdf")):
            names.append(folder.name.removesuffix("_description").removesuffix("_simple"))
    return names


def resolve_urdf(name: str) -> Path:
    """The URDF of example-robot-data that ``name`` means: a path under its robots folder
    (``go1_description/urdf/go1.urdf``), the name of a URDF file there when only one has it
    (``solo12``, ``go1``), or a robot folder (``anymal_c``: ``anymal_c_simple_description``), whose
    URDF with the shortest name is taken (``b1.urdf`` before ``b1-z1.urdf``)."""
    root = erd_root()
    direct = root / name
    if name.endswith(".urdf") and direct.is_file():
        return direct
    by_stem = sorted(p for p in root.rglob("*.urdf") if p.stem == name)
    if len(by_stem) == 1:
        return by_stem[0]
    if len(by_stem) > 1:
        listed = ", ".join(str(p.relative_to(root)) for p in by_stem)
        raise RobotError(f"example-robot-data has several URDFs named {name!r}: {listed}; name one of them")
    for folder in (root / f"{name}_description", root / f"{name}_simple_description"):
        urdfs = sorted(folder.rglob("*.urdf"), key=lambda p: (len(p.stem), p.name)) if folder.is_dir() else []
        if urdfs:
            return urdfs[0]
    raise RobotError(f"unknown example-robot-data robot {name!r}; valid choices: {', '.join(erd_robots())}")


def srdf_for(urdf: Path) -> Path | None:
    """The SRDF example-robot-data ships with ``urdf``: in the same robot folder, the one of the
    URDF's name, else the one with the shortest name; None for a URDF outside it or without one."""
    try:
        rel = Path(urdf).resolve().relative_to(erd_root().resolve())
    except (ValueError, RobotError):
        return None
    folder = erd_root() / rel.parts[0]
    srdfs = sorted(folder.rglob("*.srdf"), key=lambda p: (p.stem != Path(urdf).stem, len(p.stem), p.name))
    return srdfs[0] if srdfs else None


def erd_reference(path: Path) -> str | None:
    """``erd:<path under the robots folder>`` for a file of example-robot-data, else None (what a
    description file writes instead of a path of this machine)."""
    try:
        return "erd:" + Path(path).resolve().relative_to(erd_root().resolve()).as_posix()
    except (ValueError, RobotError):
        return None
