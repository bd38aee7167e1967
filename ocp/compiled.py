"""Where the project keeps what it compiles, and the lock that makes processes compile a thing once.

Cache: ``$CURSORIAL_CACHE`` or ``$XDG_CACHE_HOME/cursorial`` (default ``~/.cache/cursorial``). The
generated CasADi functions of the whole-body controller (:mod:`wbc.compiled_terms`) and the project's
hand-written C (:func:`c_library`: the template engine, the QP's free optimum, the MPC's condensing,
the harness's tick) live there, each under its own folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from robots.cache import cache_dir, cache_folder, touch  # noqa: F401 - the cache's one home, re-exported


def compiler() -> str | None:
    """The C compiler: ``$CC`` if it exists, else ``cc`` or ``gcc`` on the path, else None."""
    cc = os.environ.get("CC")
    return cc if cc and shutil.which(cc) else (shutil.which("cc") or shutil.which("gcc"))


@contextlib.contextmanager
def compile_lock(library: Path):
    """Held while ``library`` is compiled, so processes sharing a cache (a Dask cluster's workers, a
    test session) compile it once: the others wait here, then load it. Without ``fcntl`` (not
    POSIX) there is no lock; two processes may then both compile it (each writes it atomically)."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(library.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


log = logging.getLogger("cursorial.compiled")


def c_library(
    source: Path,
    folder: str,
    flags: Sequence[Sequence[str]],
    *,
    what: str,
    fallback: str,
    args: Sequence[str] = ("-lm",),
    key: bytes = b"",
    loader: type[ctypes.CDLL] = ctypes.CDLL,
) -> ctypes.CDLL | None:
    """The hand-written C file ``source`` as a loaded shared library, compiled once into
    ``cache_folder(folder)`` and reused by every later process.

    The library is named by a digest of the source, ``key`` (what else it depends on, e.g. headers),
    the flags and the machine, so an edit never loads a stale build. ``flags`` are tried in order (the
    first set that compiles is kept: ``-march=native`` first, a portable set after it); ``args`` go
    after the source. Processes sharing the cache compile it once (:func:`compile_lock`), and the
    library is written under a temporary name and renamed, so no process loads half a file. Without a
    compiler, a failed compile or an unwritable cache: None, with a warning saying ``what`` failed
    and that the project uses ``fallback`` instead. ``loader``: :class:`ctypes.PyDLL` for calls that
    keep the GIL (a few microseconds each)."""
    h = hashlib.sha256(source.read_bytes())
    h.update(key)
    h.update(repr([list(f) for f in flags]).encode())
    h.update(platform.machine().encode())
    path = cache_folder(folder) / f"{source.stem}-{h.hexdigest()[:20]}.so"
    try:
        if not path.exists():
            cc = compiler()
            if cc is None:
                log.warning("no C compiler for %s; %s", what, fallback)
                return None
            path.parent.mkdir(parents=True, exist_ok=True)
            with compile_lock(path):
                if not path.exists():
                    _compile(cc, source, path, flags, args, what, fallback)
        if not path.exists():
            return None
        touch(path)
        return loader(str(path))
    except OSError as exc:  # unwritable cache, no disk space, a library that does not load
        log.warning("cannot build %s in %s (%s); %s", what, path.parent, exc, fallback)
        return None


def _compile(cc: str, source: Path, path: Path, flags, args, what: str, fallback: str) -> None:
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        out = Path(tmp) / path.name
        for f in flags:
            run = subprocess.run(
                [cc, *f, "-fPIC", "-shared", str(source), "-o", str(out), *args], capture_output=True, text=True
            )
            if run.returncode == 0:
                os.replace(out, path)
                return
        log.warning("compiling %s failed (%s); %s", what, run.stderr[-300:], fallback)
