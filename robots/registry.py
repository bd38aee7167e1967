"""The robots that ``robots.load`` knows: by name (built in, or registered by :func:`register`), by
an entry point of the group ``cursorial.robots`` (another package's robot), or by the path of a
description file (``.toml``, :mod:`robots.description_file`)."""

from __future__ import annotations

from pathlib import Path

from robots.description import RobotDescription
from robots.errors import RobotError, choices_message

#: the entry-point group under which other packages publish robots: a ``RobotDescription`` or a
#: callable returning one
ENTRY_POINT_GROUP = "cursorial.robots"

_DESCRIPTIONS: dict[str, RobotDescription] = {}
#: description files already read, by resolved path and modification time
_FILES: dict[tuple[Path, int], RobotDescription] = {}


def register(description: RobotDescription) -> RobotDescription:
    if description.name in _DESCRIPTIONS:
        raise RobotError(f"robot {description.name!r} is registered twice")
    _DESCRIPTIONS[description.name] = description
    return description


def available() -> list[str]:
    """The robots by name: built in, registered, and published under the entry-point group."""
    _ensure_builtin()
    return sorted(set(_DESCRIPTIONS) | set(_entry_points()))


def is_description_file(name: str) -> bool:
    """Whether ``--robot NAME`` names a description file rather than a robot."""
    return str(name).endswith(".toml") or (("/" in str(name) or "\\" in str(name)) and Path(name).is_file())


def get(name: str) -> RobotDescription:
    """The description of robot ``name`` (a name, an entry point's name, or a description file)."""
    _ensure_builtin()
    name = str(name)
    if name in _DESCRIPTIONS:
        return _DESCRIPTIONS[name]
    if is_description_file(name):
        return _from_file(Path(name))
    points = _entry_points()
    if name in points:
        return _from_entry_point(name, points[name])
    raise RobotError(choices_message("robot", name, available()) + ", or a robot description file (.toml)")


def _from_file(path: Path) -> RobotDescription:
    from robots.description_file import load_description

    if not path.is_file():
        raise RobotError(f"robot description file not found: {path}")
    key = (path.resolve(), path.stat().st_mtime_ns)
    if key not in _FILES:
        _FILES[key] = load_description(path)
    return _FILES[key]


def _entry_points() -> dict:
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _from_entry_point(name: str, ep) -> RobotDescription:
    try:
        obj = ep.load()
    except Exception as exc:  # a broken plug-in package: one line naming it
        raise RobotError(f"robot {name!r} (entry point {ep.value!r}) cannot be imported: {exc}") from None
    desc = obj() if callable(obj) and not isinstance(obj, RobotDescription) else obj
    if not isinstance(desc, RobotDescription):
        raise RobotError(
            f"robot {name!r}: entry point {ep.value!r} gives {type(desc).__name__}, not a RobotDescription"
        )
    if desc.name not in _DESCRIPTIONS:
        _DESCRIPTIONS[desc.name] = desc
    _DESCRIPTIONS.setdefault(name, desc)
    return desc


def _ensure_builtin() -> None:
    # importing registers them; kept lazy so that importing ``robots`` stays cheap
    import robots.pantograph.description  # noqa: F401
    import robots.solo12  # noqa: F401
