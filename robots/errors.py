"""Exception root of the whole stack.

Every package has its own exception root derived from :class:`CursorialError`
(``robots.RobotError``, ``ocp.OcpError``, ``wbc.WbcError``). The CLI turns any
``CursorialError`` into one clear line and a non-zero exit code; anything else is a bug.
"""

from __future__ import annotations

from collections.abc import Iterable


class CursorialError(Exception):
    """Root of every error this project raises on purpose."""


class RobotError(CursorialError):
    """A robot description, its files or a request about a robot is wrong."""


def choices_message(what: str, value: object, valid: Iterable[object]) -> str:
    """``unknown robot 'nope'; valid choices: pantograph, solo12``."""
    listed = ", ".join(str(v) for v in valid)
    return f"unknown {what} {value!r}; valid choices: {listed}"
