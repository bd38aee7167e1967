"""``cursorial stress``: the ladder search finds the survival threshold, every family's cases are the
disturbances they claim, and a real (small) campaign writes its record, table and plot."""

import json
import math

import numpy as np
import pytest
from cli_run import cursorial

from wbc.sim import disturbances as D
from wbc.sim import stress as S


def _search(chain: S.Chain, threshold: float) -> S.Chain:
    """Drive a chain with a plant that survives exactly the magnitudes up to ``threshold`` (in the
    family's severity order)."""
    lower = chain.family.more_severe == "lower"
    while (m := chain.next_magnitude()) is not None:
        chain.record(m, m >= threshold if lower else m <= threshold)
    return chain


@pytest.mark.parametrize("threshold", [0.0004, 0.05, 0.33, 1.2, 2.7, 40.0])
def test_ladder_search_brackets_the_threshold(threshold):
    fam = S.FAMILIES["push"]
    ladder = fam.ladder
    c = _search(S.Chain(fam, "+x", 0.0, 0, ladder, 0.0, bisect_steps=3), threshold)
    lo, hi = c.largest_survived, c.first_failed
    if threshold >= ladder[-1]:
        assert lo == ladder[-1] and hi is None and len(c.tried) == len(ladder)
        return
    assert hi is not None and hi > threshold
    assert lo is None or lo <= threshold
    # above the first rung, three geometric bisections shrink a rung's ratio r to r ** (1/8)
    if lo is not None and threshold >= ladder[0]:
        rung = max(b / a for a, b in zip(ladder[:-1], ladder[1:], strict=True))
        assert hi / lo <= rung ** (1 / 8) + 1e-9
    assert len(c.tried) <= len(ladder) + 3


def test_search_for_lower_is_more_severe_and_integer_families():
    fr = S.FAMILIES["friction"]
    c = _search(S.Chain(fr, "", None, 0, fr.ladder, 0.8, bisect_steps=3), threshold=0.17)
    assert c.largest_survived >= 0.17 and c.first_failed < 0.17
    assert c.largest_survived / c.first_failed < 1.1
    lat = S.FAMILIES["latency"]
    c = _search(S.Chain(lat, "", None, 0, lat.ladder, 0.0, bisect_steps=3), threshold=6)
    assert (c.largest_survived, c.first_failed) == (6, 7)
    assert all(float(m).is_integer() for m, _ in c.tried)
    c = _search(S.Chain(lat, "", None, 0, lat.ladder, 0.0, bisect_steps=3), threshold=0)
    assert c.largest_survived is None and c.first_failed == 1  # fails at the first rung; nothing between 0 and 1


def test_every_family_makes_the_disturbance_it_names(load_robot):
    planar, free = load_robot("pantograph", "planar"), load_robot("pantograph", "free")
    for fam in S.FAMILIES.values():
        for robot in (planar, free):
            for direction in fam.directions_for(robot, "full"):
                m = fam.magnitudes(robot, "full")[2]
                d = S.make_disturbance(fam.name, m, direction, 5.0, 20.0, 3, 0.25 if fam.name == "push" else None)
                assert d.FAMILY == fam.name and D.parse(d.spec()) == d
                D.check_robot([d], robot)
                signed = {
                    "push": lambda d, a=direction: d.impulse_n_s["xyz".index(a[1])],
                    "mass": lambda d: d.fraction,
                    "com": lambda d, a=direction: d.offset_m["xy".index(a[1])],
                    "step": lambda d: d.height_m,
                    "slope": lambda d: d.degrees,
                    "force-gain": lambda d: d.fraction,
                }.get(fam.name)
                if signed is not None:
                    sign = -1.0 if direction.startswith("-") or direction == "down" else 1.0
                    assert signed(d) == pytest.approx(sign * m)
    assert "+y" not in S.FAMILIES["push"].directions_for(planar, "full")
    push = S.FAMILIES["push"].magnitudes(planar, "full")
    assert push[0] == pytest.approx(0.1 * planar.mass_kg, rel=1e-6), "pushes scale with the robot's mass"
    solo = load_robot("solo12", "planar")
    assert not S.FAMILIES["supply"].applies(solo) and S.FAMILIES["force-gain"].applies(solo)


def test_summary_takes_the_smallest_over_seeds_and_phases():
    fam = S.FAMILIES["push"]
    chains = []
    for seed, threshold in ((0, 50.0), (1, 20.0)):
        for phase in (0.0, 0.5):
            chains.append(_search(S.Chain(fam, "+x", phase, seed, (10.0, 30.0, 60.0), 0.0, 0), threshold))
    out = S.summarise(chains)["push"]["+x"]
    assert out["largest_survived"] == 10.0 and out["first_failed"] == 30.0 and out["chains"] == 4


def test_onsets_spread_over_a_stride_and_pushes_over_strides():
    base = {"steady_from_s": 6.2, "stride_period_s": 0.3, "trunk_x_m": [[0.0, 10.0], [0.0, 30.0]]}
    on = [S.onset_s(base, s, "mass") for s in range(5)]
    assert on[0] == pytest.approx(7.2) and all(7.2 <= t < 7.5 for t in on) and len(set(on)) == 5
    assert [S.onset_s(base, s, "push") for s in range(3)] == pytest.approx([7.2, 7.5, 7.8])
    assert S.x_at(base, 7.2) == pytest.approx(21.6)
    t = np.arange(0.0, 3.0, 0.001)
    assert S.moving_mean(t, np.where(t < 1.0, 0.0, 2.0))[-1] == pytest.approx(2.0)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--families", "push,wind"], ["wind", "push", "supply"]),
        (["--seeds", "0"], ["seeds", "0"]),
        (["--speed", "inf"], ["speed", "inf"]),
        (["--suite", "huge"], ["huge", "quick", "full"]),
        (["--reference", "missing.npz"], ["missing.npz"]),
        (["--robot", "nope"], ["nope", "pantograph"]),
        (["--watch", "1"], ["watch", "4", "1"]),
    ],
)
def test_stress_bad_input_is_one_line_and_writes_nothing(tmp_path, args, words):
    out = tmp_path / "st"
    proc = cursorial("stress", "bound", *args, "--out", str(out), timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("cursorial: error:"), proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert list(tmp_path.iterdir()) == []


def test_a_small_campaign_on_a_dask_cluster_writes_its_record(tmp_path):
    """Template bound at 2.5 m/s, the latency family only (quick suite, one seed), on a local Dask
    cluster: a baseline, a ladder walk and a bisection of real closed-loop runs on its workers, each
    case watched 4 s after its onset (the default 10 s is the same code for longer).
    (Not the default 3 m/s: its noise-free baseline is chaotic, main's build completes it, the
    active-set QP's falls at 7.9 s, and 1e-10 perturbations of either complete; docs/bench.md.)"""
    import distributed  # in the dev extra the suite is installed with: missing, it is an error

    out = tmp_path / "st"
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cl:
        proc = cursorial(
            "stress",
            "bound",
            "--speed",
            "2.5",
            "--families",
            "latency",
            "--watch",
            "4",
            "--scheduler",
            cl.scheduler_address,
            "--out",
            str(out),
            timeout=600,
        )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rec = json.loads((out / "stress.json").read_text())
    assert rec["schema"] == "cursorial.stress/1"
    assert rec["post_onset_s"] == rec["request"]["watch_s"] == 4.0
    (base,) = rec["baselines"]
    assert base["status"] == "completed" and base["criterion"] == "set-point"
    assert 0.2 < base["stride_period_s"] < 0.5 and base["steady_from_s"] < S.SETTLE_MAX_S
    cases = rec["cases"]
    assert cases and all(c["family"] == "latency" and c["seed"] == 0 for c in cases)
    for c in cases:
        assert c["onset_s"] == pytest.approx(max(base["steady_from_s"] + 1.0, 2.0))
        assert set(c) >= {
            "magnitude",
            "survived",
            "fall_time_s",
            "max_abs_pitch_rad",
            "max_abs_roll_rad",
            "recovery_time_s",
            "qp_failures",
            "phase",
            "direction",
            "spec",
        }
        assert c["survived"] == (not c["fell"] and abs(c["final_mean_speed_m_s"] - 2.5) <= 0.25)
        if not c["survived"] and c["fell"]:
            assert c["fall_time_s"] > c["onset_s"]
        if c["survived"]:  # watched 4 s after the onset, no more than a stride and the margin beyond
            assert c["onset_s"] + 4.0 - 0.01 <= c["sim_time_s"] <= c["onset_s"] + 4.0 + 0.5 + 0.5
    tried = [c["magnitude"] for c in cases]
    assert tried[0] == 1 and len(set(tried)) == len(tried)
    entry = rec["largest_survived"]["latency"]["-"]
    survived = [c["magnitude"] for c in cases if c["survived"]]
    failed = [c["magnitude"] for c in cases if not c["survived"]]
    assert entry["largest_survived"] == (max(survived) if survived else None)
    if failed:
        assert entry["first_failed"] == min(m for m in failed if not survived or m > max(survived))
    table = (out / "table.md").read_text()
    assert "| latency | - |" in table and "undisturbed, seed 0: completed" in table
    assert (out / "survival.png").stat().st_size > 10_000
    assert math.isfinite(rec["wall_s"])
