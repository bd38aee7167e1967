"""The harness's compiled tick (wbc/sim/fast_tick.c) against the readable loop it replaces.

Every tick of short closed loops (planar and free root, feet in flight and in stance) the compiled
state read, contact flags and forces and tilt must equal, bit for bit, what ``Robot.from_mujoco``,
``FootContacts.measure`` and ``Root.tilt`` give at the same MuJoCo state; the clip must be numpy's
(NaN and saturation included); a whole run's log must be byte for byte the readable loop's; and a
non-finite state or a fall must end both loops with the same status at the same tick."""

import dataclasses

import numpy as np
import pytest

from wbc.sim import fast_tick

DURATION_S = 0.3

pytestmark = pytest.mark.skipif(fast_tick.library() is None, reason="no C compiler or no MuJoCo headers")


def _build(root: str, duration_s: float = DURATION_S, compiled: bool = True):
    from wbc.sim.run import SimRequest, build

    request = SimRequest(gait="bound", root=root, profile="paper", duration_s=duration_s)
    robot, ctrl, sim, *_ = build(request)
    sim.config = dataclasses.replace(sim.config, compiled_tick=compiled)
    return robot, sim


@pytest.mark.parametrize("root", ["planar", "free"])
def test_measure_equals_the_readable_state_contacts_and_tilt(root):
    robot, sim = _build(root)
    checked = {"ticks": 0, "stance": 0, "flight": 0}

    def observer(s, t):  # after the tick's measure and command, before MuJoCo steps: the same state
        fast = s.fast_tick
        q, v = robot.from_mujoco(s.d.qpos.copy(), s.d.qvel.copy())
        contact, forces = s.contacts.measure(s.m, s.d)
        assert fast.q.tobytes() == q.tobytes() and fast.v.tobytes() == v.tobytes()
        assert fast.contact.tobytes() == contact.tobytes() and fast.forces.tobytes() == forces.tobytes()
        assert fast.tilt() == robot.root_kind.tilt(q)
        checked["ticks"] += 1
        checked["stance" if contact.any() else "flight"] += 1
        checked["rotated_m_s"] = max(checked.get("rotated_m_s", 0.0), float(np.abs(v[0:3] - s.d.qvel[0:3]).max()))

    sim.observers.append(observer)
    slog = sim.run()
    assert slog.status == "completed" and slog.tick_kind == "compiled"
    assert checked["ticks"] == round(DURATION_S * 1000) and checked["stance"] > 0
    if root == "free":  # the trunk turned: MuJoCo's world-frame velocity is not the trunk frame's
        assert checked["rotated_m_s"] > 1e-3


def test_clip_is_numpys_with_nan_and_saturation():
    robot, sim = _build("planar")
    fast = fast_tick.FastTick.of(sim, check_height=True)
    sim.d.ctrl[:] = 7.0
    assert fast.command_c(fast.context, -1) == fast_tick.UNSET and np.all(sim.d.ctrl == 7.0)  # no bounds yet
    rng = np.random.default_rng(3)
    nu = robot.nu
    lo, hi = -rng.uniform(1, 2, nu), rng.uniform(1, 2, nu)
    fast.bounds(lo, hi)
    for u in (np.zeros(nu), rng.uniform(-3, 3, nu), np.full(nu, np.nan), np.r_[np.inf, -np.inf, lo[2:]]):
        fast.u_cmd[:] = u
        saturated = fast.command_c(fast.context, -1)
        expected = np.minimum(np.maximum(u, lo), hi)
        assert sim.d.ctrl.tobytes() == expected.tobytes()
        assert bool(saturated) == bool((expected != u).any())
    assert fast.command_c(fast.context, 0) == fast_tick.UNSET  # no log arrays: no row written
    lo[0] = np.nan  # the envelope's arrays are read where they are: a NaN bound propagates, as in numpy
    fast.u_cmd[:] = 0.0
    fast.command_c(fast.context, -1)
    assert np.isnan(sim.d.ctrl[0]) and np.all(sim.d.ctrl[1:] == 0.0)


#: malloc, calloc and realloc returning 64-byte-aligned blocks (glibc). ProxSuite's warm-started solve
#: depends, in its last bits, on where the heap puts its temporaries (docs/bench.md): two loops that
#: allocate differently give the same bits only when every block has the same alignment
ALIGNED_MALLOC = r"""
#define _GNU_SOURCE
#include <malloc.h>
#include <string.h>
extern void *__libc_memalign(size_t, size_t);
void *malloc(size_t n) { return __libc_memalign(64, n ? n : 1); }
/* not malloc + memset: the compiler would turn that into a call of calloc, this calloc */
void *calloc(size_t a, size_t b) {
  size_t n = a * b;
  void *p = __libc_memalign(64, n ? n : 1);
  if (p) memset(p, 0, n);
  return p;
}
void *realloc(void *p, size_t n) {
  if (!p) return malloc(n);
  if (!n) { free(p); return NULL; }
  size_t old = malloc_usable_size(p);
  void *q = __libc_memalign(64, n);
  if (q) { memcpy(q, p, old < n ? old : n); free(p); }
  return q;
}
"""

#: both loops, one process, the log's channels compared byte for byte
COMPARE_RUNS = """
import dataclasses, json, sys
from wbc.sim.run import SimRequest, build
out = {}
for root in ("planar", "free"):
    runs = []
    for compiled in (True, False):
        robot, ctrl, sim, *_ = build(SimRequest(gait="bound", root=root, profile="paper", duration_s=%r))
        sim.config = dataclasses.replace(sim.config, compiled_tick=compiled)
        slog = sim.run()
        runs.append((slog.status, slog.tick_kind, sim.plant.saturated_ticks, slog.arrays()))
    (s1, k1, n1, a1), (s2, k2, n2, a2) = runs
    differ = [k for k in a1 if a1[k].dtype != a2[k].dtype or a1[k].tobytes() != a2[k].tobytes()]
    out[root] = {"status": [s1, s2], "kind": [k1, k2], "saturated": [n1, n2], "channels": [list(a1), list(a2)],
                 "differ": differ, "ticks": len(a1["t"])}
print(json.dumps(out))
"""


def test_a_run_logs_the_same_bytes_as_the_readable_loop(tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    import wbc
    from ocp.compiled import compiler

    src, lib = tmp_path / "aligned_malloc.c", tmp_path / "aligned_malloc.so"
    src.write_text(ALIGNED_MALLOC)
    made = subprocess.run([compiler(), "-O2", "-shared", "-fPIC", str(src), "-o", str(lib)], capture_output=True)
    if made.returncode != 0 or not sys.platform.startswith("linux"):
        pytest.skip("the aligned allocator needs glibc")
    root = str(Path(wbc.__file__).resolve().parents[1])
    env = {
        **os.environ,
        "LD_PRELOAD": str(lib),
        "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])),
    }
    run = subprocess.run(
        [sys.executable, "-c", COMPARE_RUNS % DURATION_S], capture_output=True, text=True, env=env, timeout=600
    )
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    for root, r in result.items():
        assert r["status"] == ["completed"] * 2 and r["kind"] == ["compiled", "readable"], (root, r)
        assert r["ticks"] == round(DURATION_S * 1000) and r["channels"][0] == r["channels"][1], root
        assert r["saturated"][0] == r["saturated"][1] and r["differ"] == [], (root, r["differ"])


@pytest.mark.parametrize("how", ["nan", "tilt", "low"])
def test_divergence_and_falls_end_both_loops_alike(how):
    ends = []
    for compiled in (True, False):
        robot, sim = _build("free", duration_s=0.05, compiled=compiled)
        q, v = robot.q_standing.copy(), np.zeros(robot.nv)
        if how == "nan":
            v[7] = np.nan
        elif how == "tilt":  # rolled by 1.3 rad about x: past the fall tilt (1.2 rad)
            q[3:7] = [np.sin(0.65), 0.0, 0.0, np.cos(0.65)]
        else:
            q[2] *= 0.4  # below half the standing height
        sim.set_state(q, v)
        slog = sim.run()
        ends.append((slog.status, slog.fell, slog.fall_time_s, slog.n))
    assert ends[0] == ends[1]
    status = ends[0][0]
    assert status.startswith("diverged: non-finite state") if how == "nan" else status.startswith("fell at t=0.000")


@pytest.mark.parametrize("compiled", [True, False])
def test_timing_the_ticks_changes_nothing_and_stamps_every_step(compiled):
    """``SimConfig.time_ticks`` (the bench's breakdown): one stamp before each of MuJoCo's steps and
    its duration, in both loops (the compiled one times its step in C), and the same log."""
    logs = []
    for timed in (False, True):
        robot, sim = _build("planar", duration_s=0.05, compiled=compiled)
        sim.config = dataclasses.replace(sim.config, time_ticks=timed)
        slog = sim.run()
        assert slog.status == "completed" and slog.tick_kind == ("compiled" if compiled else "readable")
        logs.append((slog, slog.arrays()))
    (plain, a1), (timed, a2) = logs
    assert plain.tick_stamps_s.size == 0 and len(timed.tick_stamps_s) == len(timed.physics_s) == 50
    assert np.all(np.diff(timed.tick_stamps_s) > timed.physics_s[:-1]) and np.all(timed.physics_s > 0)
    # (not byte for byte: the timing arrays can move where a later ProxSuite workspace lands, and its
    # vector kernels' rounding with it; the aligned-allocator test above has the bytes)
    assert all(np.allclose(a1[k], a2[k], rtol=0.0, atol=1e-9) for k in a1)
