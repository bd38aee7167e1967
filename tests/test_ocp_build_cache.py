"""The OCP's build cache (:mod:`ocp.problem.build_cache`): a problem built from the disk's entries is the
problem built from nothing (same functions, same optimum), and a changed model or option never reads
another's entry."""

from __future__ import annotations

import dataclasses
import importlib
import logging

import numpy as np
import pytest

from ocp import warmstart
from ocp.gait import build_problem
from ocp.problem import PeriodicGaitProblem, SolverSettings, build_cache, solve

solve_module = importlib.import_module("ocp.problem.solve")  # the module (``ocp.problem.solve`` is the function)


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    """A fresh cache folder, and no solver or derivative functions kept by this process (the session's are
    put back afterwards)."""
    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.delenv(build_cache.DISABLE_ENV, raising=False)
    saved = dict(solve_module._SOLVERS), dict(solve_module._DERIVATIVES)
    _forget_solvers()
    yield tmp_path
    _forget_solvers()
    solve_module._SOLVERS.update(saved[0])
    solve_module._DERIVATIVES.update(saved[1])


def _forget_solvers() -> None:
    solve_module._SOLVERS.clear()
    solve_module._DERIVATIVES.clear()


def _solve(problem):
    return solve(problem, warmstart.template_guess(problem), SolverSettings.for_start("template"), start="template")


def test_cached_problem_reaches_the_fresh_optimum(load_robot, empty_cache):
    """The second build reads the first's entries (node functions and their derivatives) and solves to the
    same optimum (1e-6 relative) and point; its node functions give the fresh ones' numbers."""
    robot = load_robot("pantograph", "planar")
    fresh = build_problem(robot, "bound", 3.0, reference="impulse", nodes=12)
    assert not fresh.build_cache_hit
    first = _solve(fresh)
    assert not fresh.derivatives_cache_hit
    assert len(list((empty_cache / build_cache.FOLDER).glob(f"*{build_cache.SUFFIX}"))) == 2
    _forget_solvers()
    cached = build_problem(robot, "bound", 3.0, reference="impulse", nodes=12)
    assert cached.build_cache_hit
    second = _solve(cached)
    assert cached.derivatives_cache_hit
    assert abs(second.objective / first.objective - 1.0) < 1e-6
    np.testing.assert_allclose(second.x, first.x, rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(1)
    x = first.x + 0.01 * rng.normal(size=fresh.nw)
    assert fresh.residuals(x) == cached.residuals(x)
    assert fresh.objective(x) == cached.objective(x)


def test_changed_model_or_option_is_a_miss(load_robot, empty_cache):
    """A heavier body or another cost weight builds its own entry; the heavier model's dynamics differ
    (reading the stored entry would have been wrong), the same model and options hit."""
    import copy

    robot = load_robot("pantograph", "planar")
    base = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    assert not base.build_cache_hit
    again = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    assert again.build_cache_hit
    model = copy.deepcopy(robot.model)
    body = model.inertias[1]
    body.mass = body.mass * 1.5
    model.inertias[1] = body
    heavier = dataclasses.replace(robot, model=model, data=model.createData())
    changed = build_problem(heavier, "bound", 3.0, reference="impulse", nodes=10)
    assert not changed.build_cache_hit
    q, v = robot.q_standing, np.zeros(robot.nv)
    a, f = np.zeros(robot.nv), np.zeros(3 * len(robot.feet))
    u = np.zeros(base.nu)
    r_base = np.asarray(base.dynamics_residual(q, v, a, u, f)).ravel()
    r_changed = np.asarray(changed.dynamics_residual(q, v, a, u, f)).ravel()
    assert np.abs(r_changed - r_base).max() > 0.1 * np.abs(r_base).max()  # gravity of 1.5x the body's mass
    weights = dataclasses.replace(base.options.weights, body_z=2.0 * base.options.weights.body_z + 1.0)
    other = PeriodicGaitProblem(robot, base.reference, dataclasses.replace(base.options, weights=weights))
    assert not other.build_cache_hit
    assert len(list((empty_cache / build_cache.FOLDER).glob(f"*{build_cache.SUFFIX}"))) == 3


def test_corrupt_entry_is_rebuilt(load_robot, empty_cache, caplog):
    """A truncated entry is logged, rebuilt and written again whole."""
    robot = load_robot("pantograph", "planar")
    first = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    (entry,) = (empty_cache / build_cache.FOLDER).glob(f"*{build_cache.SUFFIX}")
    entry.write_bytes(entry.read_bytes()[:100])
    with caplog.at_level(logging.WARNING, logger="cursorial.ocp"):
        rebuilt = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    assert not rebuilt.build_cache_hit
    assert any("cannot be read" in r.getMessage() for r in caplog.records)
    assert build_cache.load(entry.stem) is not None
    x = warmstart.template_guess(first)
    assert first.objective(x) == rebuilt.objective(x)
