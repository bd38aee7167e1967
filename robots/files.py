"""Files written whole or not at all: the one atomic writer of the stack.

Every file the project writes for a reader (gait files, libraries, logs, summaries, plots, videos)
goes through here. The content goes to a hidden temporary file beside the target (same folder, so
the same file system), which is flushed to disk and renamed over the target (:func:`os.replace`).
A reader sees the old file or the new one, never a part of one; a failure (an exception, Ctrl-C)
leaves the target as it was and no temporary file behind. The new file is readable as the umask
allows (not the owner-only mode of :func:`tempfile.mkstemp`).

It lives in ``robots``, the lowest layer, so that every layer (``robots`` <- ``ocp`` <- ``wbc`` <-
``cursorial``) can use it without importing upward. ::

    atomic_write_json(out / "summary.json", {"fell": False})
    with atomic_path(out / "plots.png") as tmp:  # a writer that needs a file name
        fig.savefig(tmp)
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np

from robots.errors import CursorialError

#: temporary files start with this (hidden, and recognisable if a crash leaves one)
TEMP_PREFIX = ".tmp-"


@contextmanager
def atomic_path(path: str | os.PathLike, *, parents: bool = False) -> Iterator[Path]:
    """A temporary file name beside ``path`` for a writer that needs a name (matplotlib's
    ``savefig``, PIL, ffmpeg): it exists (empty) and ends in ``path``'s suffix, so writers that
    choose a format by the suffix choose the right one. When the block ends normally, the file
    there replaces ``path`` whole; when it raises, the temporary file is removed and ``path`` is
    untouched. ``parents=True`` creates missing parent folders first and removes the ones it
    created if the write fails."""
    path = Path(path)
    created: list[Path] = []  # innermost first
    tmp: Path | None = None
    try:
        if parents:
            folder = path.parent
            while not folder.exists():
                created.append(folder)
                folder = folder.parent
            for folder in reversed(created):
                folder.mkdir()
        fd, name = tempfile.mkstemp(prefix=f"{TEMP_PREFIX}{path.stem}-", suffix=path.suffix, dir=path.parent)
        os.close(fd)
        tmp = Path(name)
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
        tmp = None
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        for folder in created:
            try:
                folder.rmdir()
            except OSError:
                break
        raise


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object], *, parents: bool = False) -> Path:
    """Call ``write(fh)`` with a binary file open on a temporary file and move it over ``path``."""
    path = Path(path)
    with atomic_path(path, parents=parents) as tmp, open(tmp, "wb") as fh:
        write(fh)
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, parents: bool = False) -> Path:
    """Write ``data`` to ``path`` whole or not at all; returns the path."""
    return atomic_write(path, lambda fh: fh.write(data), parents=parents)


def atomic_write_text(path: str | os.PathLike, text: str, *, parents: bool = False) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"), parents=parents)


def source_digest(*modules) -> bytes:
    """Digest of the source files of ``modules`` (module objects or classes): a cached file is
    made again whenever the code that makes it changes."""
    import hashlib
    import inspect

    h = hashlib.sha256()
    for path in sorted({inspect.getsourcefile(m) for m in modules}):
        h.update(Path(path).read_bytes())
    return h.digest()


def numpy_to_json(value: object) -> object:
    """``json.dumps``'s ``default`` for numpy scalars and arrays (everything else is an error)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def atomic_write_json(
    path: str | os.PathLike,
    data: object,
    *,
    indent: int | None = 2,
    default: Callable[[object], object] | None = numpy_to_json,
    sort_keys: bool = False,
    parents: bool = False,
) -> Path:
    """Write ``data`` as JSON (and a final newline) to ``path`` whole or not at all; numpy scalars
    and arrays become numbers and lists. The text is made before the file is touched, so data JSON
    cannot hold leaves the old file in place."""
    text = json.dumps(data, indent=indent, default=default, sort_keys=sort_keys) + "\n"
    return atomic_write_text(path, text, parents=parents)


def atomic_write_npz(
    path: str | os.PathLike, arrays: Mapping[str, object], *, compressed: bool = True, parents: bool = False
) -> Path:
    """Write ``arrays`` as a NumPy ``.npz`` archive (compressed unless ``compressed=False``) to
    ``path`` whole or not at all; returns the path (no ``.npz`` is appended to it)."""
    save = np.savez_compressed if compressed else np.savez
    return atomic_write(path, lambda fh: save(fh, **arrays), parents=parents)


def _umask() -> int:
    """The process's umask, read without changing it where the system says it (Linux)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _probe_folder(folder: Path, prefix: str, error: type[Exception]) -> Path:
    """The nearest existing folder at or above ``folder``, checked writable with a temporary file
    (removed at once); raises ``error("<prefix> (<why>)")`` otherwise."""
    anchor = folder
    while not anchor.exists() and anchor != anchor.parent:
        anchor = anchor.parent
    if not anchor.is_dir():
        raise error(f"{prefix} ({str(anchor)!r} is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=anchor)
    except OSError as exc:
        raise error(f"{prefix} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)
    return anchor


def check_output_folder(path: str | os.PathLike, *, what: str = "output folder", error: type[Exception] | None = None):
    """``path`` as a folder a command can write later, checked before any work and without creating
    anything: an existing folder, or a new one under the nearest existing (writable) folder.
    Raises ``error`` (default :class:`robots.errors.CursorialError`) with one line."""
    error = error or CursorialError
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise error(f"{what} {str(out)!r} is a file")
    _probe_folder(out, f"{what} {str(out)!r} is not writable", error)
    return out


def check_output_file(
    path: str | os.PathLike, *, what: str = "file", suffix: str | None = None, error: type[Exception] | None = None
) -> Path:
    """``path`` as a file that can be written later (not a folder, ending in ``suffix``, its folder
    writable or creatable), checked without creating anything; one-line ``error`` otherwise."""
    error = error or CursorialError
    path = Path(path)
    if path.is_dir():
        raise error(f"{what} {str(path)!r} is a folder; give a file name" + (f" ending in {suffix}" if suffix else ""))
    if suffix is not None and path.suffix != suffix:
        raise error(f"{what} {str(path)!r} must end in {suffix}")
    _probe_folder(path.parent, f"cannot write {what} {str(path)!r}: its folder is not writable", error)
    return path
