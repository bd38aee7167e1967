"""Bad input, profiles, the apex map, the CLI and the robot-derived body."""

from __future__ import annotations

import json
import math

import pytest
from scipy.optimize import brentq

from ocp import OcpError
from ocp.templates import models
from ocp.templates.params import LegParams
from ocp.templates.scenario import parse_profile
from ocp.templates.slip import apex_map


def test_unknown_template_names_the_choices():
    with pytest.raises(OcpError, match="slip, dslip, bound, gallop"):
        models.build("trot")
    with pytest.raises(OcpError, match="paper, tuned"):
        models.build("bound", "fast")


def test_negative_stiffness_rejected():
    with pytest.raises(OcpError, match="stiffness_n_per_m"):
        LegParams("leg", 0.0, 0.0, -1.0, 0.0, 0.6, 0.7)
    with pytest.raises(OcpError, match="stiffness_n_per_m"):
        apex_map(80, -1.0, 1.0, 1.2, 1.0, 5.0)


@pytest.mark.parametrize("text", ["fast", "const:", "const:x", "const:-1", "", "const:nan"])
def test_bad_profile(text):
    with pytest.raises(OcpError, match="paper, const:V"):
        parse_profile(text)


def test_profiles():
    p = parse_profile("paper")
    assert [p.speed(t) for t in (5, 30, 50, 90)] == [0.0, 2.5, 5.0, 5.0]
    assert p.hold_window(100.0) == (60.0, 100.0)
    c8 = parse_profile("const:8")
    assert (c8.speed(3.0), c8.speed(42.0), c8.speed(80.0)) == (0.0, 4.0, 8.0)
    assert c8.hold_window(c8.default_duration_s) == (84.0, 124.0)


def test_apex_map_conserves_energy():
    m, k, l0, g = 80.0, 20000.0, 1.0, 9.81
    r = apex_map(m, k, l0, math.radians(68), 1.0, 5.0)
    e0 = 0.5 * m * 25 + m * g * 1.0
    e1 = 0.5 * m * r.speed_m_s**2 + m * g * r.apex_height_m
    assert abs(e1 - e0) / e0 < 1e-9
    assert r.peak_leg_force_n > m * g
    assert 0 < r.stance_time_s < math.pi * math.sqrt(m / k) * 1.5


def test_apex_map_symmetric_fixed_point():
    """The angle for which the stance is symmetric returns the apex to itself."""
    m, k, l0, h, v = 80.0, 20000.0, 1.0, 1.0, 5.0

    def dh(a):
        return apex_map(m, k, l0, a, h, v).apex_height_m - h

    a = brentq(dh, math.radians(64), math.radians(72), xtol=1e-14)
    r = apex_map(m, k, l0, a, h, v)
    assert r.apex_height_m == pytest.approx(h, abs=1e-9)
    assert r.speed_m_s == pytest.approx(v, abs=1e-7)


def test_apex_map_errors():
    with pytest.raises(OcpError, match="cannot touch down"):
        apex_map(80, 20000, 1.0, math.radians(80), 0.9, 5.0)
    with pytest.raises(OcpError, match="without a flight phase"):
        apex_map(80, 20000, 1.0, math.radians(35), 1.0, 3.0)


def test_cli_bad_inputs(tmp_path, capsys):
    from cursorial.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["template", "trot", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert main(["template", "slip", "--profile", "warp", "--out", str(tmp_path / "o")]) == 2
    assert "const:V" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["template", "slip", "--out", str(blocker / "sub")]) == 2


def test_cli_short_run_writes_files(tmp_path):
    from cursorial.cli import main

    out = tmp_path / "run"
    assert main(["template", "slip", "--profile", "const:2", "--duration", "4", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "fell",
        "speed_rms_error_m_s",
        "hold_window_s",
        "strides",
        "apex_height_range_m",
        "pitch_range_rad",
        "sim_time_s",
        "wall_s",
    ):
        assert key in summary
    assert (out / "log.npz").exists() and (out / "slip.png").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp-")]


def test_body_from_robot():
    robots = pytest.importorskip("robots")
    if not hasattr(robots, "load"):
        pytest.skip("robots.load is not built yet")
    pytest.importorskip("pinocchio")
    from ocp.templates.robot import body_from_robot, hips_from_robot

    robot = robots.load("pantograph", "planar")
    body = body_from_robot(robot)
    assert body.mass_kg == pytest.approx(75.0, rel=0.02)
    assert 3.0 < body.pitch_inertia_kg_m2 < 12.0
    hips = hips_from_robot(robot)
    assert hips["FL"] == pytest.approx(0.35, abs=0.03) and hips["HL"] == pytest.approx(-0.35, abs=0.03)


def test_apex_map_soft_leg_error():
    with pytest.raises(OcpError, match="reaches the ground"):
        apex_map(80, 20000, 1.0, math.radians(20), 1.0, 3.0)
