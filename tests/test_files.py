"""The one atomic writer (robots.files): a file is replaced whole or not at all, and a failure
leaves neither a part of the new file nor a temporary file behind."""

import json
import os

import numpy as np
import pytest

from robots.files import (
    TEMP_PREFIX,
    atomic_path,
    atomic_write,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_npz,
    atomic_write_text,
)


class Boom(Exception):
    pass


def _half_then_fail(fh):
    fh.write(b"the first half of a new file")
    fh.flush()
    raise Boom("mid-write")


def test_a_failure_mid_write_leaves_no_file_and_no_temporary(tmp_path):
    with pytest.raises(Boom):
        atomic_write(tmp_path / "new.bin", _half_then_fail)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("interrupt", [Boom, KeyboardInterrupt])
def test_a_failure_mid_write_keeps_the_old_file_whole(tmp_path, interrupt):
    path = tmp_path / "data.json"
    path.write_text('{"old": true}\n')

    def fail(fh):
        fh.write(b'{"new": ')
        raise interrupt()

    with pytest.raises(interrupt):
        atomic_write(path, fail)
    assert path.read_text() == '{"old": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["data.json"]


def test_an_existing_file_is_replaced_whole(tmp_path):
    path = tmp_path / "table.md"
    path.write_text("x" * 10_000)  # longer than the new content: nothing of it may remain
    reader = open(path)  # a reader that opened the old file keeps reading the old file, whole
    try:
        assert atomic_write_text(path, "short\n") == path
        assert path.read_text() == "short\n"
        assert reader.read() == "x" * 10_000
    finally:
        reader.close()
    assert [p.name for p in tmp_path.iterdir()] == ["table.md"]


def test_json_that_cannot_be_written_leaves_the_old_file(tmp_path):
    path = tmp_path / "summary.json"
    atomic_write_json(path, {"fell": False})
    with pytest.raises(TypeError):
        atomic_write_json(path, {"fell": object()})
    assert json.loads(path.read_text()) == {"fell": False}
    assert path.read_text().endswith("}\n")
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_npz_round_trip_keeps_the_name(tmp_path):
    arrays = {"t": np.linspace(0.0, 1.0, 11), "contact": np.eye(4, dtype=bool)}
    for compressed in (True, False):
        path = atomic_write_npz(tmp_path / f"log{int(compressed)}.npz", arrays, compressed=compressed)
        with np.load(path) as z:
            assert sorted(z.files) == ["contact", "t"]
            assert np.array_equal(z["t"], arrays["t"]) and np.array_equal(z["contact"], arrays["contact"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log0.npz", "log1.npz"]  # no .npz.npz


def test_a_writer_that_needs_a_name_gets_the_target_suffix(tmp_path):
    """matplotlib picks the format by the suffix: the temporary file must end in .png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    path = tmp_path / "plot.png"
    with atomic_path(path) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.name.startswith(TEMP_PREFIX)
        fig.savefig(tmp)
        assert not path.exists()  # nothing at the target until the block ends
    plt.close(fig)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["plot.png"]


def test_missing_folders_are_made_and_removed_again_on_failure(tmp_path):
    path = tmp_path / "a" / "b" / "gait.npz"
    with pytest.raises(Boom):
        atomic_write(path, _half_then_fail, parents=True)
    assert list(tmp_path.iterdir()) == []
    atomic_write_bytes(path, b"ok", parents=True)
    assert path.read_bytes() == b"ok"
    with pytest.raises(FileNotFoundError):  # without parents=True a missing folder is an error
        atomic_write_bytes(tmp_path / "c" / "x.bin", b"")


def test_the_new_file_is_readable_as_the_umask_allows(tmp_path):
    old = os.umask(0o027)
    try:
        path = atomic_write_bytes(tmp_path / "g.npz", b"")
    finally:
        os.umask(old)
    assert os.stat(path).st_mode & 0o777 == 0o640  # not mkstemp's owner-only 0600
