"""The generated RK4 step of the template engine is bit-identical to the readable reference step."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from reference_template_stepper import rk4_step

from ocp.templates import models, scenario
from ocp.templates.engine.state import leg_constants
from ocp.templates.engine.stepper import compile_step, hip_groups, shape_of

CASES = [(name, preset) for name in models.template_names() for preset in models.PRESETS]


def _constants(model):
    b = model.body
    return b.gravity_m_s2, 1.0 / b.mass_kg, 1.0 / b.pitch_inertia_kg_m2


def _act(hips, legs, feet, rest, thrust, tau):
    """The stance set of the legs with a finite foot point (the engine's layout, built here)."""
    out = []
    for bx, bz, idx in hips:
        group = tuple(
            (legs[i].stiffness_n_per_m, legs[i].damping_n_s_per_m, rest[i], feet[i], thrust[i], tau[i])
            for i in idx
            if math.isfinite(feet[i])
        )
        if group:
            out.append((bx, bz, group))
    return tuple(out)


@pytest.mark.parametrize(("name", "preset"), CASES)
def test_generated_step_equals_reference_on_a_run(name, preset):
    """From the states of a run (hops in place, then the ramp), with its stance sets, thrusts and hip
    torques, over a whole tick and a part of one: the same bits."""
    model = models.build(name, preset)
    legs = leg_constants(model)
    hips = hip_groups(legs)
    consts = _constants(model)
    res, _ = scenario.run(model, profile="paper", duration_s=14.0)
    log = res.log
    shapes = set()
    n = 0
    for j in range(0, log["t"].size, 7):
        s = tuple(float(log[k][j]) for k in ("x", "z", "pitch", "vx", "vz", "pitch_rate"))
        act = _act(hips, legs, *(log[k][j].tolist() for k in ("foot_x", "rest_length", "thrust", "hip_torque")))
        step = compile_step(act, *consts)
        shapes.add(shape_of(act))
        for h in (1e-3, 3.7e-4):
            assert step(s, h) == rk4_step(s, h, act, *consts), (j, act)
            n += 1
    assert n > 100  # the paper presets fall within seconds
    assert () in shapes and len(shapes) > 1  # flights and stances were stepped


@pytest.mark.parametrize("name", models.template_names())
def test_generated_step_equals_reference_for_every_stance_set(name):
    """Every subset of the legs in stance, each leg with and without a hip torque, random states."""
    model = models.build(name)
    legs = leg_constants(model)
    hips = hip_groups(legs)
    consts = _constants(model)
    rng = np.random.default_rng(7)
    n_leg = len(legs)
    for stance in itertools.product((False, True), repeat=n_leg):
        for torques in itertools.product((False, True), repeat=n_leg):
            for _ in range(3):
                s = (
                    rng.uniform(-1, 1),
                    rng.uniform(0.45, 0.7),
                    rng.uniform(-0.3, 0.3),
                    rng.uniform(-1, 6),
                    rng.uniform(-2, 2),
                    rng.uniform(-3, 3),
                )
                feet = [
                    s[0] + leg.hip_x_m + rng.uniform(-0.3, 0.3) if on else math.nan
                    for leg, on in zip(legs, stance, strict=True)
                ]
                rest = [leg.rest_length_m - rng.uniform(0, 0.04) for leg in legs]
                thrust = rng.uniform(-50, 400, n_leg).tolist()
                tau = [rng.uniform(-40, 40) if on else 0.0 for on in torques]
                act = _act(hips, legs, feet, rest, thrust, tau)
                h = rng.uniform(0.0, 1e-3)
                assert compile_step(act, *consts)(s, h) == rk4_step(s, h, act, *consts), (stance, torques)
