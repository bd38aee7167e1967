"""The cache's folders, last-use times and pruning (robots.cache, ``cursorial cache``)."""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import casadi as ca
import pytest

from cursorial.cli import main
from ocp.problem import build_cache
from robots import cache
from robots.errors import CursorialError

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.delenv(build_cache.DISABLE_ENV, raising=False)
    return tmp_path


def _bundle():
    x = ca.SX.sym("x", 2)
    return {"f": ca.Function("f", [x], [ca.dot(x, x)])}, {"n": 2}


def _age(path: Path, days: float) -> None:
    t = time.time() - days * cache.SECONDS_PER_DAY
    os.utime(path, (t, t))


def test_prune_removes_only_entries_unused_for_the_days_and_a_hit_counts_as_use(empty_cache):
    old, recent = build_cache.key("test-old"), build_cache.key("test-recent")
    for entry in (old, recent):
        assert build_cache.cached(entry, _bundle)[1] is False  # built and written
        assert build_cache.cached(entry, _bundle)[1] is True  # read back
    _age(build_cache.path_of(old), 10)
    _age(build_cache.path_of(recent), 10)
    (functions, _), hit = build_cache.cached(recent, _bundle)  # a hit: used now
    assert hit and float(functions["f"](ca.DM([3, 4]))) == 25.0
    dry = cache.prune(5, dry_run=True)
    assert (dry.removed_files, dry.kept_files) == (1, 1) and build_cache.path_of(old).exists()
    result = cache.prune(5)
    assert result.removed_files == 1 and result.removed_bytes > 0
    assert not build_cache.path_of(old).exists() and build_cache.path_of(recent).exists()
    assert build_cache.cached(old, _bundle)[1] is False  # rebuilt after pruning


def test_clear_touches_only_the_cache_folders(empty_cache):
    build_cache.cached(build_cache.key("test-clear"), _bundle)
    foreign = empty_cache / "notes"
    foreign.mkdir()
    (foreign / "keep.json").write_text("{}")
    (empty_cache / "keep.txt").write_text("x")
    assert main(["cache", "--clear", "--json"]) == 0
    assert not list((empty_cache / build_cache.FOLDER).iterdir())
    assert (foreign / "keep.json").exists() and (empty_cache / "keep.txt").exists()


def test_usage_counts_entries_and_ages(empty_cache, capsys):
    build_cache.cached(build_cache.key("test-usage"), _bundle)
    _age(build_cache.path_of(build_cache.key("test-usage")), 3)
    assert main(["cache", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    folder = report["folders"][build_cache.FOLDER]
    assert folder["files"] == 1 and folder["bytes"] == build_cache.path_of(build_cache.key("test-usage")).stat().st_size
    assert folder["oldest_days"] == pytest.approx(3, abs=0.01)
    assert report["folders"]["qp"] == {"files": 0, "bytes": 0, "newest_days": None, "oldest_days": None}


def test_bad_folder_and_days_are_one_clear_error(empty_cache, capsys):
    with pytest.raises(ValueError, match="not in robots.cache.CACHE_FOLDERS"):
        cache.cache_folder("elsewhere")
    with pytest.raises(CursorialError, match="one of the cache's"):
        cache.prune(1, ["elsewhere"])
    with pytest.raises(SystemExit) as exc:
        main(["cache", "--folders", "qp,elsewhere"])
    assert exc.value.code == 2 and "'elsewhere' is not a cache folder" in capsys.readouterr().err
    assert main(["cache", "--prune-days", "-1"]) == 2


def test_every_cache_path_is_made_through_the_registry():
    """A writer that built ``cache_dir() / name`` itself would put a folder the cache command never sees."""
    offenders = []
    for package in ("robots", "ocp", "wbc", "cursorial"):
        for path in (ROOT / package).rglob("*.py"):
            if path.name == "cache.py" and path.parent.name == "robots":
                continue
            if re.search(r"cache_dir\(\)\s*/", path.read_text()):
                offenders.append(str(path.relative_to(ROOT)))
    assert not offenders
