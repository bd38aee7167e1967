"""ocp.compiled.c_library: the one builder of the project's hand-written C."""

import ctypes
import logging

import pytest

from ocp.compiled import c_library, compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

#: a folder of the cache (robots.cache.CACHE_FOLDERS), here under a temporary cache
FOLDER = "template_engine"
SOURCE = "double twice(double x) { return 2.0 * x; }\n"


def test_compiles_once_loads_and_keys_by_source(tmp_path, monkeypatch):
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "twice.c"
    src.write_text(SOURCE)
    lib = c_library(src, FOLDER, [("-O2",)], what="twice", fallback="none")
    lib.twice.argtypes, lib.twice.restype = [ctypes.c_double], ctypes.c_double
    assert lib.twice(1.25) == 2.5
    built = sorted((tmp_path / "cache" / FOLDER).glob("*.so"))
    assert len(built) == 1
    c_library(src, FOLDER, [("-O2",)], what="twice", fallback="none")  # a hit: nothing new
    assert sorted((tmp_path / "cache" / FOLDER).glob("*.so")) == built
    src.write_text(SOURCE + "int other(void) { return 3; }\n")  # an edit is another library
    c_library(src, FOLDER, [("-O2",)], what="twice", fallback="none")
    assert len(list((tmp_path / "cache" / FOLDER).glob("*.so"))) == 2
    c_library(src, FOLDER, [("-O2",)], what="twice", fallback="none", key=b"headers v2")
    assert len(list((tmp_path / "cache" / FOLDER).glob("*.so"))) == 3


def test_a_flag_set_that_fails_falls_to_the_next(tmp_path, monkeypatch):
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "twice.c"
    src.write_text(SOURCE)
    lib = c_library(src, FOLDER, [("-fno-such-flag-at-all",), ("-O1",)], what="twice", fallback="none")
    assert lib is not None


def test_a_source_that_does_not_compile_is_none_with_a_warning_and_no_file(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "broken.c"
    src.write_text("double twice(double x) { return 2.0 * ; }\n")
    with caplog.at_level(logging.WARNING, logger="cursorial.compiled"):
        assert c_library(src, FOLDER, [("-O2",)], what="the broken thing", fallback="the readable path") is None
    assert "compiling the broken thing failed" in caplog.text and "the readable path" in caplog.text
    assert not list((tmp_path / "cache" / FOLDER).glob("*.so"))
    assert not [p for p in (tmp_path / "cache" / FOLDER).iterdir() if p.is_dir()]  # no temporary left
