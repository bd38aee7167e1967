"""Bad arguments: one clear line on stderr, exit code 2, no traceback, no output folder."""

import subprocess
import sys
from pathlib import Path

import pytest
from cli_run import ENV, assert_one_line_error, cursorial


@pytest.mark.parametrize(
    "args, words",
    [
        (["compare", "--gait", "canter", "--speed", "3"], ["canter", "bound", "gallop"]),
        (["compare", "--gait", "bound", "--speed", "20"], ["20", "0.5", "8"]),
        (["compare", "--gait", "bound", "--speed", "0.1"], ["0.1", "0.5 to 8"]),
        (["compare", "--gait", "bound", "--speed", "nan"], ["nan"]),
        (["compare", "--gait", "gallop", "--speed", "3", "--root", "floating"], ["floating", "planar"]),
        (["compare", "--gait", "bound", "--speed", "3", "--robot", "nope"], ["nope", "pantograph"]),
    ],
)
def test_compare_bad_arguments(tmp_path, args, words):
    out = tmp_path / "cmp"
    assert_one_line_error(cursorial(*args, "--out", str(out)), *words)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary folder left behind either


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    for cmd in (["compare", "--gait", "bound", "--speed", "3"], ["demo"]):
        out = blocker / "sub"
        assert_one_line_error(cursorial(*cmd, "--out", str(out)), "not writable")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_foreign_folder_is_not_replaced(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    assert_one_line_error(cursorial("demo", "--out", str(tmp_path)), "not an output of cursorial")
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]
    assert not any(p.name.startswith(".") for p in Path(tmp_path.parent).iterdir() if tmp_path.name in p.name)


def test_unknown_benchmark():
    proc = cursorial("bench", "nope")
    assert_one_line_error(proc, "nope", "all", "template", "ocp", "wbc")
    assert proc.stdout == ""


@pytest.mark.parametrize(
    "make, args, words",
    [
        (lambda d: d / "nope", [], ["nope", "does not exist", "run_all.sh"]),
        (lambda d: d, [], ["none of the peers' venvs", "venv_croc", "venv_tsid"]),
        (lambda d: d, ["--rounds", "2"], ["rounds", ">= 3", "2"]),
    ],
)
def test_bench_peers_bad_folder_or_rounds_fail_before_any_bench(tmp_path, make, args, words):
    proc = cursorial("bench", "template", "--quick", "--peers", str(make(tmp_path)), *args)
    assert_one_line_error(proc, *words)
    assert proc.stdout == ""


def test_bench_peers_reports_each_missing_peer(tmp_path):
    """A folder with one peer's venv and script: the others are missing (reported, not an error)."""
    from cursorial.peers import PEERS, check_dir
    from robots.errors import CursorialError

    croc = PEERS["crocoddyl"]
    (tmp_path / croc.venv / "bin").mkdir(parents=True)
    (tmp_path / croc.venv / "bin" / "python").symlink_to(sys.executable)
    (tmp_path / "scripts").mkdir()
    with pytest.raises(CursorialError, match="none of the peers"):  # a venv without its script is no peer
        check_dir(tmp_path)
    (tmp_path / "scripts" / croc.script).write_text("")
    missing = check_dir(tmp_path)
    assert set(missing) == {"tsid", "placo"}
    assert "venv_tsid" in missing["tsid"] and "venv_placo" in missing["placo"]


def test_sim_rejects_negative_velocity_noise(tmp_path):
    out = tmp_path / "run"
    proc = cursorial("sim", "bound", "--velocity-noise", "-0.1", "--out", str(out))
    assert_one_line_error(proc, "-0.1", "velocity noise")
    assert not out.exists()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--seed", "-1"], ["seed", "-1"]),
        (["--duration", "1e9"], ["duration", "1000000000", "600"]),
        (["--duration", "-2"], ["duration", "-2"]),
        (["--profile", "flying:abc"], ["flying:abc", "accepted forms"]),
        (["--robot", "nope"], ["nope", "pantograph"]),
        (["--video", "run.avi"], ["run.avi", ".mp4"]),
        (["--yaw-rate", "nan"], ["yaw rate", "nan"]),
        (["--root", "free", "--lateral-speed", "inf"], ["lateral speed", "inf"]),
        (["--yaw-rate", "0.5"], ["planar", "root free"]),
        (["--root", "free", "--controller", "baseline", "--yaw-rate", "0.5"], ["baseline", "qp, mpc"]),
        (["--root", "free", "--lateral-speed", "0.3"], ["template mode", "gait file"]),
    ],
)
def test_sim_bad_arguments_write_nothing(tmp_path, args, words):
    out = tmp_path / "run"
    assert_one_line_error(cursorial("sim", "bound", *args, "--out", str(out)), *words)
    assert list(tmp_path.iterdir()) == []


def test_sim_rejects_a_gait_file_of_another_gait(tmp_path, gait_file):
    """`sim bound --reference` a gallop gait file: one line, nothing written (the positional gait and
    the file's are compared before anything runs)."""
    path = gait_file("pantograph", "planar", "gallop", 3.0)
    out = tmp_path / "run"
    assert_one_line_error(cursorial("sim", "bound", "--reference", str(path), "--out", str(out)), "gallop", "bound")
    assert not out.exists()


def test_gait_rejects_a_warm_start_of_another_gait(tmp_path, gait_file):
    """`gait bound --warm-start` a gallop gait file, or a file that does not exist: one line, exit 2,
    nothing written (checked before the solve)."""
    path = gait_file("pantograph", "planar", "gallop", 3.0)
    out = tmp_path / "b.npz"
    for warm, words in ((path, ["gallop", "bound"]), (tmp_path / "none.npz", ["none.npz", "no such gait file"])):
        proc = cursorial("gait", "bound", "--speed", "3", "--warm-start", str(warm), "--out", str(out))
        assert_one_line_error(proc, *words)
    assert list(tmp_path.iterdir()) == []


def test_sim_interrupted_keeps_its_log(tmp_path):
    """Ctrl-C during a long run: exit 130, and log.npz and summary.json hold the run so far."""
    import json
    import signal
    import time

    import numpy as np
    import psutil

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cursorial.cli",
            "sim",
            "bound",
            "--profile",
            # (not flying:3: the noise-free 3 m/s start is chaotic, main's build completed it, the
            # active-set QP's falls at 7.9 s; 2.5 m/s holds on both, see docs/bench.md)
            "flying:2.5",
            "--duration",
            "300",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        # Ctrl-C as in a terminal, however this suite was started: a background job of a
        # non-interactive shell (nohup ... &) ignores SIGINT, and its children would inherit that
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    p = psutil.Process(proc.pid)
    deadline = time.monotonic() + 120
    while p.cpu_times().user < 6.0 and time.monotonic() < deadline:  # past the build, in the loop
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("interrupted at t=")
    t = np.load(out / "log.npz")["t"]
    assert 0.5 < t[-1] < 300 and t[-1] == pytest.approx(summary["sim_time_s"])
