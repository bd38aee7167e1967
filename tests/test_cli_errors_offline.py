"""The offline commands (gait, template, library) and gait files given to sim: bad input is one line
on stderr, exit code 2, no traceback, and nothing written (no file, no folder, no temporary).

One real solve serves the module: ``cursorial gait bound --speed 0`` (a bound in place, ~2 s of
IPOPT), which is also the check that a 0 m/s gait is written, read back and passes the independent
check. The damaged gait files are that file truncated, or with one byte of a member flipped.
"""

import json
import os
import struct
import zipfile

import numpy as np
import pytest
from cli_run import assert_one_line_error, cursorial

from ocp import gaitfile
from ocp.gaitfile import GaitFileError


def listing(folder) -> list[str]:
    """Every path under ``folder`` (hidden temporaries included), relative, sorted."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture(scope="module")
def zero_bound(tmp_path_factory):
    """``cursorial gait bound --speed 0`` into a folder that does not exist yet: (process, path)."""
    path = tmp_path_factory.mktemp("gait") / "new" / "zero.npz"
    return cursorial("gait", "bound", "--speed", "0", "--out", str(path)), path


# ------------------------------------------------------------------------------ 0 m/s (item 5)
def test_bound_in_place_is_written_read_back_and_checked(zero_bound, load_robot):
    proc, path = zero_bound
    assert proc.returncode == 0, proc.stderr
    assert [p.name for p in path.parent.iterdir()] == ["zero.npz"]  # folder made on success, no temporary
    with np.load(path, allow_pickle=False) as data:
        written = json.loads(str(data["meta"]))
    # IPOPT's mean speed is ~1e-12 m/s either side of 0: written as 0
    assert written["speed_m_s"] == 0.0 and written["stride_length_m"] == 0.0
    robot = load_robot("pantograph", "planar")
    gait = gaitfile.load(path, robot, gait="bound")
    assert gait.speed_m_s == 0.0
    residuals = gaitfile.check(gait, robot)
    assert gaitfile.failures(residuals) == {}
    # in place: the trunk returns to where it started, within the solver's tolerance
    assert abs(gait.q[-1, 0] - gait.q[0, 0]) < 1e-6


def test_gait_in_place_within_tolerance_is_zero_and_backwards_is_rejected(zero_bound, load_robot, tmp_path):
    robot = load_robot("pantograph", "planar")
    gait = gaitfile.load(zero_bound[1], robot)
    period = gait.period_s
    tiny = gaitfile.Gait({**gait.meta, "speed_m_s": -9.6e-13, "stride_length_m": -9.6e-13 * period}, *_arrays(gait))
    back = gaitfile.load(gaitfile.save(tiny, tmp_path / "tiny.npz"), robot)
    assert back.speed_m_s == 0.0 and back.stride_length_m == 0.0
    slow_back = gaitfile.Gait({**gait.meta, "speed_m_s": -0.01, "stride_length_m": -0.01 * period}, *_arrays(gait))
    with pytest.raises(GaitFileError, match=r"speed_m_s must be a number >= 0 m/s.*-0\.01"):
        gaitfile.save(slow_back, tmp_path / "new" / "back.npz")
    assert listing(tmp_path) == ["tiny.npz"]  # neither the file nor its folder


def _arrays(gait):
    return gait.t, gait.q, gait.v, gait.a, gait.u, gait.f, gait.contact


# ------------------------------------------------------------------------ damaged files (item 1)
def _member_data(blob: bytes, path, member: str) -> tuple[int, int]:
    """Offset and size of ``member``'s (stored or compressed) data inside the zip ``blob``."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    off = info.header_offset
    name_len, extra_len = struct.unpack("<HH", blob[off + 26 : off + 30])  # local file header
    return off + 30 + name_len + extra_len, info.compress_size


def _damaged(good, folder, how: str):
    """A copy of the gait file ``good``: truncated to half, or one byte of q's data flipped, as
    written (stored members) or re-saved compressed (deflated members)."""
    blob = good.read_bytes()
    if how == "truncated":
        out = folder / "truncated.npz"
        out.write_bytes(blob[: len(blob) // 2])
        return out
    src = good
    if how == "flipped-compressed":
        with np.load(good, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        src = folder / "compressed.npz"
        np.savez_compressed(src, **arrays)
        blob = src.read_bytes()
    start, size = _member_data(blob, src, "q.npy")
    damaged = bytearray(blob)
    damaged[start + size // 2] ^= 0xFF
    out = folder / f"{how}.npz"
    out.write_bytes(bytes(damaged))
    return out


DAMAGE = ("truncated", "flipped-stored", "flipped-compressed")


@pytest.mark.parametrize("how", DAMAGE)
def test_loader_rejects_damaged_gait_file(zero_bound, tmp_path, how, load_robot):
    bad = _damaged(zero_bound[1], tmp_path, how)
    with pytest.raises(GaitFileError, match="not a readable .npz gait file, damaged or truncated") as err:
        gaitfile.load(bad, load_robot("pantograph", "planar"))
    assert str(bad) in str(err.value) and "\n" not in str(err.value)
    if how != "truncated":
        assert "CRC" in str(err.value) or "zlib.error" in str(err.value)


def test_compressed_gait_file_loads(zero_bound, tmp_path):
    """The loader reads a deflated .npz too (what the damaged compressed case starts from)."""
    with np.load(zero_bound[1], allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez_compressed(tmp_path / "c.npz", **arrays)
    np.testing.assert_array_equal(gaitfile.load(tmp_path / "c.npz").q, arrays["q"])


@pytest.mark.parametrize("how", ("truncated", "flipped-stored"))
def test_sim_rejects_damaged_reference(zero_bound, tmp_path, how):
    bad = _damaged(zero_bound[1], tmp_path, how)
    out = tmp_path / "run"
    proc = cursorial("sim", "bound", "--reference", str(bad), "--out", str(out), "--duration", "0.5")
    assert_one_line_error(proc, bad.name, "damaged or truncated")
    assert not out.exists(), "sim validates its reference before it creates --out"


# -------------------------------------------------------------------- gait --out (item 2)
# --speed 12 (the pantograph cannot bound that fast: IPOPT ends Infeasible) shows that the output is
# checked before the solve: after it, the line would be IPOPT's verdict, not the path's
def _blocker(tmp_path):
    (tmp_path / "file.txt").write_text("not a folder")
    (tmp_path / "folder.npz").mkdir()
    return listing(tmp_path)


@pytest.mark.parametrize(
    "out, words",
    [
        ("folder.npz", ["folder.npz", "is a folder"]),
        (".", ["is a folder"]),
        ("file.txt/g.npz", ["file.txt", "not a folder"]),
        ("file.txt/new/g.npz", ["file.txt", "not a folder"]),
        ("g.txt", ["g.txt", "must end in .npz"]),
        ("new/g", ["new/g", "must end in .npz"]),
    ],
)
def test_gait_rejects_unusable_output_before_solving(tmp_path, out, words):
    before = _blocker(tmp_path)
    proc = cursorial("gait", "bound", "--speed", "12", "--out", str(tmp_path / out))
    assert_one_line_error(proc, *words)
    assert proc.stdout == ""
    assert listing(tmp_path) == before


@pytest.mark.skipif(
    os.geteuid() == 0, reason="running as root: root writes into a mode 0o555 folder, so there is no read-only folder"
)
def test_gait_rejects_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        for out in (ro / "g.npz", ro / "new" / "g.npz"):
            assert_one_line_error(cursorial("gait", "bound", "--speed", "12", "--out", str(out)), "not writable")
        assert listing(tmp_path) == ["ro"]
    finally:
        ro.chmod(0o755)


# --------------------------------------------------------------- speeds and nodes (items 3, 4)
@pytest.mark.parametrize("speed", ["inf", "nan", "-1", "-inf", "20.5"])
def test_gait_rejects_speed_out_of_range(tmp_path, speed):
    proc = cursorial("gait", "bound", f"--speed={speed}", "--out", str(tmp_path / "g.npz"))  # = for -inf
    assert_one_line_error(proc, f"speed {float(speed)!r} m/s", "valid: 0 to 20 m/s")
    assert listing(tmp_path) == []


@pytest.mark.parametrize(
    "args, words",
    [
        (["--ipopt", "not_an_option=1"], ["not_an_option", "No such IPOPT option"]),
        (["--ipopt", "mu_strategy=bogus"], ["mu_strategy", "bogus", "not a valid setting"]),
        (["--ipopt", "mu_init=-1"], ["mu_init", "-1"]),
        (["--ipopt", "mu_init"], ["'mu_init'", "KEY=VALUE"]),
        (["--ipopt", "max_iter=5"], ["max_iter", "--max-iter"]),
        (["--max-iter", "0"], ["max iter 0", "1 to 100000"]),
    ],
)
def test_gait_rejects_bad_ipopt_options_before_solving(tmp_path, args, words):
    proc = cursorial("gait", "bound", "--speed", "3", *args, "--out", str(tmp_path / "g.npz"))
    assert_one_line_error(proc, *words)
    assert listing(tmp_path) == []


def test_gait_ipopt_options_reach_the_solve_and_its_file(tmp_path):
    """``--ipopt`` and ``--max-iter`` are IPOPT's: an iteration limit below what the 3 m/s bound needs
    ends the solve unsolved (nothing written); enough iterations with the monotone barrier solve it,
    and the file records the options."""
    out = tmp_path / "g.npz"
    monotone = ["--ipopt", "mu_strategy=monotone", "--ipopt", "mu_init=1e-3"]
    short = cursorial("gait", "bound", "--speed", "3", *monotone, "--max-iter", "2", "--out", str(out))
    assert short.returncode != 0 and "Maximum_Iterations_Exceeded" in short.stderr, short.stderr[-500:]
    assert listing(tmp_path) == []
    proc = cursorial("gait", "bound", "--speed", "3", *monotone, "--max-iter", "200", "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-2000:]
    g = gaitfile.load(out)
    assert g.meta["solver"]["ipopt_options"] == {"max_iter": 200, "mu_strategy": "monotone", "mu_init": 1e-3}
    assert g.meta["solver"]["success"] and 2 < g.meta["solver"]["iterations"] <= 200


@pytest.mark.parametrize("speed", ["nan", "inf", "-1"])
def test_template_periodic_rejects_speed_out_of_range(tmp_path, speed):
    out = tmp_path / "orbit"
    proc = cursorial("template", "bound", "--periodic", "--speed", speed, "--out", str(out))
    assert_one_line_error(proc, f"periodic speed {float(speed)!r} m/s", "valid: 0 to 20 m/s")
    assert listing(tmp_path) == []


@pytest.mark.parametrize(
    "nodes, words",
    [("0", ["nodes", "got 0", ">= 8"]), ("7", ["got 7", ">= 8"]), ("-40", ["got -40"]), ("4.5", ["--nodes", "4.5"])],
)
def test_gait_rejects_bad_node_count(tmp_path, nodes, words):
    proc = cursorial("gait", "bound", "--speed", "3", "--nodes", nodes, "--out", str(tmp_path / "g.npz"))
    assert_one_line_error(proc, *words)
    assert listing(tmp_path) == []


# --------------------------------------------------------------------------- template --out (item 7)
@pytest.mark.parametrize(
    "args, words",
    [
        (["bound", "--profile", "fast"], ["'fast'", "paper", "const:V"]),
        (["bound", "--profile", "const:nan"], ["const:nan"]),
        (["bound", "--robot", "nope"], ["nope", "pantograph", "solo12"]),
        (["bound", "--duration", "-1"], ["-1.0", "positive"]),
        (["bound", "--periodic", "--speed", "nan"], ["nan", "0 to 20"]),
        (["bound", "--periodic", "--robot", "nope"], ["nope", "pantograph"]),
    ],
)
def test_template_bad_arguments_leave_no_folder(tmp_path, args, words):
    out = tmp_path / "new" / "run"
    assert_one_line_error(cursorial("template", *args, "--out", str(out)), *words)
    assert listing(tmp_path) == []


def test_template_output_under_a_file(tmp_path):
    (tmp_path / "file.txt").write_text("not a folder")
    for out in ("file.txt", "file.txt/run"):
        proc = cursorial("template", "bound", "--periodic", "--out", str(tmp_path / out))
        assert_one_line_error(proc, "file.txt")
    assert listing(tmp_path) == ["file.txt"]


def test_template_periodic_in_place_writes_a_new_folder(tmp_path):
    """0 m/s is the low end of the template's range too; the folder appears with its files."""
    out = tmp_path / "new" / "orbit"
    proc = cursorial("template", "bound", "--periodic", "--speed", "0", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert listing(out) == ["orbit.json", "orbit.npz"]


# ------------------------------------------------------------------------------------ library
@pytest.mark.parametrize(
    "speeds, words",
    [
        ("1:inf:1", ["inf", "0 to 20"]),
        ("nan", ["nan", "0 to 20"]),
        ("-1,2", ["-1 m/s", "0 to 20"]),
        ("0:21:1", ["21 m/s", "0 to 20"]),
        ("0:20:1e-6", ["more than 1000"]),
    ],
)
def test_library_rejects_bad_speeds(tmp_path, speeds, words):
    out = tmp_path / "lib"
    assert_one_line_error(cursorial("library", "--gait", "bound", f"--speeds={speeds}", "--out", str(out)), *words)
    assert listing(tmp_path) == []


def test_library_rejects_unusable_folder(tmp_path):
    (tmp_path / "file.txt").write_text("not a folder")
    for out, words in (("file.txt", ["is a file"]), ("file.txt/lib", ["not writable", "not a folder"])):
        proc = cursorial("library", "--gait", "bound", "--speeds", "1,2", "--out", str(tmp_path / out))
        assert_one_line_error(proc, *words)
    assert listing(tmp_path) == ["file.txt"]
