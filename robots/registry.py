"""The robots that ``robots.load`` knows, by name."""

from __future__ import annotations

from robots.description import RobotDescription
from robots.errors import RobotError, choices_message

_DESCRIPTIONS: dict[str, RobotDescription] = {}


def register(description: RobotDescription) -> RobotDescription:
    if description.name in _DESCRIPTIONS:
        raise RobotError(f"robot {description.name!r} is registered twice")
    _DESCRIPTIONS[description.name] = description
    return description


def available() -> list[str]:
    _ensure_builtin()
    return sorted(_DESCRIPTIONS)


def get(name: str) -> RobotDescription:
    _ensure_builtin()
    if name not in _DESCRIPTIONS:
        raise RobotError(choices_message("robot", name, sorted(_DESCRIPTIONS)))
    return _DESCRIPTIONS[name]


def _ensure_builtin() -> None:
    # importing registers them; kept lazy so that importing ``robots`` stays cheap
    import robots.pantograph.description  # noqa: F401
    import robots.solo12  # noqa: F401
