"""Cache keys for what the templates compute (fits to a robot, periodic orbits): a digest of the
inputs and of the code that turns them into the result (every module of ``ocp.templates``), so an
edit of either makes a new key and the old entry is never read again."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np


def canonical(value):
    """``value`` (a template's parameters) as nested tuples whose repr does not depend on the
    process: sets sorted (a frozenset's order follows the string hash, salted per process)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = dataclasses.fields(value)
        return (type(value).__name__, tuple((f.name, canonical(getattr(value, f.name))) for f in fields))
    if isinstance(value, (set, frozenset)):
        return ("set", tuple(sorted(repr(canonical(v)) for v in value)))
    if isinstance(value, dict):
        return ("dict", tuple(sorted((repr(canonical(k)), canonical(v)) for k, v in value.items())))
    if isinstance(value, (list, tuple)):
        return tuple(canonical(v) for v in value)
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes())
    return value


def templates_digest(version: str, *parts: bytes | str, length: int = 24) -> str:
    """The hex digest of ``version`` (a cache format's own tag), the source of every module of
    ``ocp.templates`` and ``parts`` (bytes, or text: a :func:`canonical` repr)."""
    h = hashlib.sha256()
    h.update(version.encode())
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        h.update(path.read_bytes())
    for part in parts:
        h.update(part if isinstance(part, bytes) else part.encode())
    return h.hexdigest()[:length]
