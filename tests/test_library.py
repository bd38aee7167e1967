"""Gait libraries: speed sweeps through concurrent.futures (a local Dask cluster and local processes)."""

import json

import numpy as np
import pytest

from ocp import OcpError, gaitfile
from ocp.library import INDEX_SCHEMA, build_library, load_library, make_executor, parse_speeds


def test_parse_speeds():
    assert parse_speeds("1:5:0.5") == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
    assert parse_speeds("3,1,2") == [1.0, 2.0, 3.0]
    for bad in ("1:5:0", "5:1:1", "a:b:c", "-1,2"):
        with pytest.raises(OcpError, match="speeds"):
            parse_speeds(bad)


def _check_library(directory, speeds, load_robot):
    lib = load_library(directory)
    assert lib.index["schema"] == INDEX_SCHEMA and lib.speeds == speeds
    robot = load_robot("pantograph", "planar")
    starts = {}
    for entry in lib.index["entries"]:
        gait = gaitfile.load(directory / entry["file"], robot)
        assert gait.speed_m_s == pytest.approx(entry["speed_m_s"])
        assert gaitfile.failures(gaitfile.check(gait, robot)) == {}
        starts[entry["speed_m_s"]] = (entry["start"], entry["warm_from_m_s"])
    return starts


def test_library_on_a_local_dask_cluster(tmp_path, load_robot):
    import distributed  # in the dev extra the suite is installed with: missing, it is an error

    speeds = [2.5, 3.0, 3.5]
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        executor, close = make_executor(2, cluster.scheduler_address)
        try:
            index = build_library("pantograph", "planar", "bound", speeds, tmp_path, executor, 2, "impulse")
        finally:
            close()
    assert [e["status"] for e in index["entries"]] == ["Solve_Succeeded"] * 3
    starts = _check_library(tmp_path, speeds, load_robot)
    # two workers: two seeds from the template, the third speed warm-started from a solved neighbour
    seeds = [s for s, (start, _) in starts.items() if start == "template"]
    warm = {s: w for s, (start, w) in starts.items() if start.startswith("neighbour")}
    assert len(seeds) == 2 and len(warm) == 1
    ((speed, source),) = warm.items()
    assert source in seeds and abs(source - speed) == pytest.approx(0.5)
    assert json.loads((tmp_path / "index.json").read_text()) == index


def test_library_cli_with_local_processes(tmp_path, load_robot, capsys):
    from cursorial.cli import main

    out = tmp_path / "lib"
    code = main(
        [
            "library",
            "--gait",
            "bound",
            "--speeds",
            "3:3.5:0.5",
            "--out",
            str(out),
            "--workers",
            "1",
            "--reference",
            "impulse",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "2/2 speeds solved" in printed and "cost of transport against speed" in printed
    assert (out / "cost_of_transport.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    index = json.loads((out / "index.json").read_text())
    assert index["complete"] is True and index["objective"] == "smooth" and index["reference"] == "impulse"
    assert index["options"]["period_bounds"] == [0.5, 2.0] and index["options"]["trunk_height_band_m"] is None
    weight_n = load_robot("pantograph", "planar").mass_kg * 9.81
    for e in index["entries"]:  # the energy figures of each gait file's meta, per speed
        with np.load(out / e["file"]) as data:
            meta = json.loads(str(data["meta"]))
        assert e["supply_energy_j_per_m"] == pytest.approx(meta["energy"]["supply_energy_j_per_m"])
        assert e["cost_of_transport"] == pytest.approx(e["positive_work_j"] / (weight_n * e["stride_length_m"]))
    starts = _check_library(out, [3.0, 3.5], load_robot)
    assert starts[3.5] == ("template", None) and starts[3.0][1] == 3.5


def test_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(OcpError, match="Dask scheduler"):
        make_executor(1, "tcp://127.0.0.1:1", timeout_s=2.0)


def test_parse_speeds_in_range():
    assert parse_speeds("0:2:1") == [0.0, 1.0, 2.0]  # 0: a gait in place
    assert parse_speeds("-0,20") == [0.0, 20.0]
    for bad, words in (("1:inf:1", "inf m/s"), ("nan", "nan m/s"), ("0:21:1", "21 m/s"), ("0:20:1e-6", "1000")):
        with pytest.raises(OcpError, match=words):
            parse_speeds(bad)


def test_library_with_a_speed_in_place(tmp_path, load_robot):
    """0 m/s in a library: 1 m/s from the template, 0 m/s warm-started from it; both written,
    read back through the library and passing the independent check."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as executor:
        index = build_library("pantograph", "planar", "bound", [0.0, 1.0], tmp_path / "lib", executor, 1)
    assert [e["status"] for e in index["entries"]] == ["Solve_Succeeded"] * 2
    starts = _check_library(tmp_path / "lib", [0.0, 1.0], load_robot)
    assert starts[0.0][1] == 1.0
    lib = load_library(tmp_path / "lib")
    gait = lib.gait(0.0, load_robot("pantograph", "planar"), gait="bound")
    assert gait.speed_m_s == 0.0 and gait.stride_length_m == 0.0
    with pytest.raises(gaitfile.GaitFileError, match="holds a bound, not a gallop"):
        lib.gait(1.0, gait="gallop")


def test_continuation_retries_failed_speeds_from_a_solved_neighbour():
    """A group whose seed failed (its speeds tried from their own starts only) is walked from the
    neighbouring group's solved end, outwards; a speed is not retried from the same neighbour twice."""
    from ocp.library import _continuations

    speeds = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    solved = {0.5: "b05", 1.0: "b10"}
    tried = {0.0: {1.0, None}, 1.5: {None}, 2.0: {None}, 2.5: {None}}
    chains = _continuations(speeds, solved, tried)
    # 0 m/s failed from 1.0 only (the chain's anchor), not from 0.5: retried; 1.5-2.5 upwards from 1.0
    assert [(c.anchor_speed, c.speeds, c.retry) for c in chains] == [(0.5, [0.0], True), (1.0, [1.5, 2.0, 2.5], True)]
    tried = {0.0: {0.5, 1.0, None}, 1.5: {1.0, None}, 2.0: {None}, 2.5: {None}}
    assert _continuations(speeds, solved, tried) == []
    assert _continuations(speeds, {s: s for s in speeds}, {}) == []
