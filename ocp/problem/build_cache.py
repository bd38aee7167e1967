"""The OCP's symbolic functions kept on disk, so a problem built before builds again in a fraction of the time.

Building a :class:`~ocp.problem.builder.PeriodicGaitProblem` from nothing spends most of its time on
symbolic work that depends only on the model and the problem's options, never on the speed or the
reference: the robot's SX dynamics (:class:`~ocp.dynamics.SymbolicDynamics`), one node's constraints
and cost, and that node's Jacobian and Hessian after common-subexpression elimination (the solo12
free-root bound: 1.4 s, 0.5 s and 2.4 s of CPU on a loaded core). :func:`cached` stores such a bundle
of casadi Functions (``Function.serialize``, text) with a little metadata, as one JSON document
(no pickle: loading an entry runs no code), under ``$CURSORIAL_CACHE/ocp_build/<key>.json`` and
loads it in milliseconds in any later process.

The key (:func:`key`) is a digest of everything the bundle is built from: the robot's digest (its
Pinocchio model: tree, inertias, limits; its feet, trunk, actuation and standing pose), the problem's
options and structure, the source of the modules that build it and the CasADi version, so a changed
model, option or builder never reads another's entry. An entry is written to a temporary file in the
same folder and renamed into place (atomic: a concurrent reader sees the whole entry or none, a killed
writer leaves none); an entry that cannot be read is logged and rebuilt. An unwritable cache only
costs the next process the build.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from robots.cache import cache_folder, touch
from robots.files import source_digest

log = logging.getLogger("cursorial.ocp")

#: bump when what the bundles hold changes (invalidates every entry)
BUILD_CACHE_VERSION = "2"
#: the cache's folder (:data:`robots.cache.CACHE_FOLDERS`)
FOLDER = "ocp_build"
#: set to "0" to build everything in the process (no reads, no writes)
DISABLE_ENV = "CURSORIAL_OCP_BUILD_CACHE"
#: an entry's file name ending
SUFFIX = ".json"

Bundle = tuple[dict[str, ca.Function], dict]


def _generator_modules():
    import ocp.dynamics
    import ocp.problem.actuation
    import ocp.problem.builder
    import ocp.problem.objectives

    return (
        sys.modules[__name__],
        *ocp.dynamics.generator_modules(),
        ocp.problem.actuation,
        ocp.problem.builder,
        ocp.problem.objectives,
    )


_SOURCE: list[bytes] = []


def key(*parts: bytes | str) -> str:
    """The entry name of a bundle built from ``parts`` (with the builder's source and CasADi's version)."""
    if not _SOURCE:
        _SOURCE.append(source_digest(*_generator_modules()))
    h = hashlib.sha256()
    h.update(BUILD_CACHE_VERSION.encode())
    h.update(ca.__version__.encode())
    h.update(_SOURCE[0])
    for part in parts:
        h.update(part if isinstance(part, bytes) else part.encode())
        h.update(b"\0")
    return h.hexdigest()[:32]


def enabled() -> bool:
    return os.environ.get(DISABLE_ENV, "1") != "0"


def path_of(entry: str) -> Path:
    return cache_folder(FOLDER) / f"{entry}{SUFFIX}"


def _plain(value):
    """``json``'s fallback for the metadata's numpy values (arrays to lists, scalars to numbers); the
    builder turns them back with ``np.asarray``."""
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in the OCP build cache")


def load(entry: str) -> Bundle | None:
    """The bundle stored under ``entry``, or None when there is none or it cannot be read (logged)."""
    path = path_of(entry)
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        payload = json.loads(data)
        if payload.get("version") != BUILD_CACHE_VERSION:
            raise ValueError(f"version {payload.get('version')!r}")
        functions = {name: ca.Function.deserialize(text) for name, text in payload["functions"].items()}
        touch(path)
        return functions, payload["meta"]
    except Exception as exc:  # a corrupt or foreign file: rebuilt (and overwritten) by the caller
        log.warning("the OCP build cache entry %s cannot be read (%s); building it again", path.name, exc)
        return None


def save(entry: str, bundle: Bundle) -> None:
    """Write ``bundle`` under ``entry`` atomically (temporary file in the same folder, then a rename)."""
    functions, meta = bundle
    payload = {
        "version": BUILD_CACHE_VERSION,
        "functions": {name: fn.serialize() for name, fn in functions.items()},
        "meta": meta,
    }
    path = path_of(entry)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{entry}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as out:
                json.dump(payload, out, default=_plain)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as exc:
        log.warning("cannot write the OCP build cache entry %s (%s)", path, exc)


def cached(entry: str, build: Callable[[], Bundle]) -> tuple[Bundle, bool]:
    """``(bundle, hit)``: the bundle under ``entry`` if stored, else ``build()``'s, stored for the next process."""
    if enabled():
        found = load(entry)
        if found is not None:
            return found, True
    bundle = build()
    if enabled():
        save(entry, bundle)
    return bundle, False
