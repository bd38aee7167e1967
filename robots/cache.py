"""The project's cache of derived files: where it is, what each folder holds, and keeping it small.

Compiled libraries (the QP's, the tick terms', the MPC's, the OCP's derivatives), the OCP's serialised
node functions and the templates' fits to a robot are made once and kept in :func:`cache_dir`, one
folder per kind (:data:`CACHE_FOLDERS`; every writer names its folder through :func:`cache_folder`).
Entries are keyed by what they depend on (source, model, options), so an edit makes new entries and
the old ones stay until removed: ``cursorial cache`` reports each folder's size (:func:`usage`) and
removes entries not used for a number of days or all of them (:func:`prune`). A file's
modification time is its last use: readers call :func:`touch` on a hit. Removing an entry is always
safe: the next process that needs it builds it again. Only the listed folders are ever touched, so a
``$CURSORIAL_CACHE`` pointing at a folder with other files in it loses none of them.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from robots.errors import CursorialError

#: every folder of the cache and what it holds
CACHE_FOLDERS: Mapping[str, str] = {
    "fast_tick": "the planar tick's compiled C",
    "free_optimum": "the QP's free optimum and active-set solver",
    "mpc": "the MPC's generated dynamics and horizons, its C condensing",
    "ocp_build": "the OCP's node functions and derivatives",
    "ocp_nlp": "the OCP's compiled derivatives (SolverSettings(compiled=True))",
    "qp": "the whole-body QP's generated C, per robot and task set",
    "template": "template mode's generated reference and measurement",
    "template_engine": "the templates' compiled stepper",
    "template_fit": "templates fitted to a robot's leg effort",
    "template_orbit": "templates' periodic orbits for flying starts",
    "terms": "the WBC's generated per-tick dynamics terms, per robot",
}

SECONDS_PER_DAY = 86400.0


def cache_dir() -> Path:
    """The project's cache of derived files (compiled libraries, template fits):
    ``$CURSORIAL_CACHE``, else ``$XDG_CACHE_HOME/cursorial`` (default ``~/.cache/cursorial``). Every
    process of a user shares it; what goes in is written atomically and keyed by what it depends on."""
    root = os.environ.get("CURSORIAL_CACHE")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "cursorial"


def cache_folder(name: str) -> Path:
    """``cache_dir() / name`` for a folder listed in :data:`CACHE_FOLDERS` (any other name is a bug)."""
    if name not in CACHE_FOLDERS:
        raise ValueError(f"cache folder {name!r} is not in robots.cache.CACHE_FOLDERS; known: {sorted(CACHE_FOLDERS)}")
    return cache_dir() / name


def touch(path: str | os.PathLike) -> None:
    """Mark a cached file as used now (its modification time, which :func:`prune` reads); best effort:
    a read-only cache is fine."""
    try:
        os.utime(path)
    except OSError:
        pass


@dataclass(frozen=True)
class FolderUsage:
    """One cache folder: its entries (files, a compile's temporary folder counted as one file each)."""

    name: str
    what: str
    files: int
    bytes: int
    #: days since the most and the least recently used entry (None when empty)
    newest_days: float | None
    oldest_days: float | None


def _entries(folder: Path) -> Iterable[os.DirEntry]:
    try:
        with os.scandir(folder) as it:
            yield from list(it)
    except FileNotFoundError:
        return


def _size(entry: os.DirEntry) -> int:
    if entry.is_dir(follow_symlinks=False):
        return sum(p.stat().st_size for p in Path(entry.path).rglob("*") if p.is_file())
    return entry.stat(follow_symlinks=False).st_size


def usage(now: float | None = None) -> list[FolderUsage]:
    """Every listed folder's count, size and entry ages (folders that do not exist yet: zero)."""
    now = time.time() if now is None else now
    out = []
    for name, what in CACHE_FOLDERS.items():
        files, size, ages = 0, 0, []
        for entry in _entries(cache_dir() / name):
            files += 1
            size += _size(entry)
            ages.append((now - entry.stat(follow_symlinks=False).st_mtime) / SECONDS_PER_DAY)
        out.append(FolderUsage(name, what, files, size, min(ages) if ages else None, max(ages) if ages else None))
    return out


@dataclass(frozen=True)
class PruneResult:
    removed_files: int
    removed_bytes: int
    kept_files: int


def prune(
    older_than_days: float | None, folders: Iterable[str] | None = None, *, dry_run: bool = False, now=None
) -> PruneResult:
    """Remove the entries of ``folders`` (default: all listed) not used for ``older_than_days`` days
    (None: every entry). ``dry_run``: count only."""
    names = list(CACHE_FOLDERS) if folders is None else list(folders)
    unknown = [n for n in names if n not in CACHE_FOLDERS]
    if unknown:
        raise CursorialError(f"cache folder {unknown[0]!r} is not one of the cache's: {', '.join(CACHE_FOLDERS)}")
    if older_than_days is not None and not older_than_days >= 0:
        raise CursorialError(f"--prune-days {older_than_days}: must be a number of days >= 0")
    now = time.time() if now is None else now
    removed = removed_bytes = kept = 0
    for name in names:
        for entry in _entries(cache_dir() / name):
            age = (now - entry.stat(follow_symlinks=False).st_mtime) / SECONDS_PER_DAY
            if older_than_days is not None and age < older_than_days:
                kept += 1
                continue
            size = _size(entry)
            if not dry_run:
                try:
                    if entry.is_dir(follow_symlinks=False):
                        shutil.rmtree(entry.path)
                    else:
                        os.unlink(entry.path)
                except FileNotFoundError:  # another process removed it first
                    continue
            removed += 1
            removed_bytes += size
    return PruneResult(removed, removed_bytes, kept)
