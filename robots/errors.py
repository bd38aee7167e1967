"""Exception root of the whole stack.

Every package has its own exception root derived from :class:`CursorialError`
(``robots.RobotError``, ``ocp.OcpError``, ``wbc.WbcError``; the command line, package
``cursorial``, raises ``CursorialError`` itself). The CLI turns any ``CursorialError`` into one
clear line and a non-zero exit code; anything else is a bug.

The root lives here, in ``robots``, although it is named after the project, because ``robots`` is
the lowest layer (``robots`` <- ``ocp`` <- ``wbc`` <- ``cursorial``, nothing imports upward): every
layer can derive from it and raise it, and the CLI can catch every layer's errors, without any
layer importing one above it. The one atomic file writer (:mod:`robots.files`) lives here for the
same reason.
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
