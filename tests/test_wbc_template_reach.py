"""Template mode's late feet under ``--controller mpc`` (``TemplateMode.reach_late_feet``): a foot of a
template leg in stance that is off the ground reaches down for it, so the leg carries its share.

solo12's start from rest in template mode drops it onto its feet at about 1 m/s; its front feet bounce
off the first landing. Aimed at the floor below their hips they hovered a hair above it for 0.1 s while
the template kept the leg in stance: the QP gave them no force, the trunk sank onto them (front legs
0.27 -> 0.06 m) and pitched nose-down to 0.64 rad on the hind pair alone (docs/mpc.md, "solo12 under
the MPC, session 14")."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.sim.run import SimRequest, build

DURATION_S = 0.4


@pytest.fixture(scope="module")
def solo12_start():
    setup = build(
        SimRequest(
            gait="bound", robot="solo12", root="free", profile="const:1", controller="mpc", duration_s=DURATION_S
        )
    )
    slog = setup.sim.run()
    return setup, slog.arrays()


def test_the_mpc_gives_template_mode_a_reach_of_its_legs_froude_speed(solo12_start):
    from wbc.sources.predictive import MpcSettings

    setup, _ = solo12_start
    template = setup.source
    expected = MpcSettings().late_reach_m_s(setup.robot.leg_rest_length_m)
    assert template.reach_speed_m_s == pytest.approx(expected, rel=1e-12)
    assert 0.5 < template.reach_speed_m_s < 0.8  # 0.412 sqrt(g 0.24 m)


def test_a_stance_leg_off_the_ground_finds_it_again(solo12_start):
    """From the first touch-down on, a foot whose template leg is in stance is back on the ground
    within 40 ms of losing it (25 ms measured; aimed at the floor, 117 ms); the legs then carry the
    trunk: no leg folds below 0.6 of the template's rest length (0.19 m of 0.28; aimed at the floor
    the front legs folded to 0.06 m) and the pitch stays under 0.35 rad, issue 16's line, through the
    start (0.05 rad; aimed at the floor 0.64)."""
    setup, log = solo12_start
    template = setup.source
    dt = float(log["t"][1] - log["t"][0])
    stance_leg = log["template_stance"].astype(bool)  # per template leg
    contact = log["contact"].astype(bool)  # per foot, measured
    first = np.flatnonzero(contact.any(axis=1))[0]
    longest = 0
    for j, group in enumerate(template.groups):
        for i in group:
            off = stance_leg[first:, j] & ~contact[first:, i]
            run = 0
            for o in off:
                run = run + 1 if o else 0
                longest = max(longest, run)
    assert longest * dt <= 0.04
    rest = np.array([leg.rest_length_m for leg in template.model.legs])  # the start's legs (m)
    assert (log["leg_length_m"][first:] > 0.6 * rest).all()
    q = log["q"]
    x, y, z, w = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    assert np.abs(pitch).max() < 0.35
