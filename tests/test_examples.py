"""The quick examples run as documented (real components, short settings)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize(
    "script,args,expect",
    [
        ("pantograph_bound_ocp.py", [], "failed checks: none"),
        ("pantograph_bound_template_sim.py", ["2"], "completed"),
    ],
)
def test_example_runs(script, args, expect, tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert expect in out.stdout, out.stdout


def _readings(out: str) -> dict[int, tuple[float, float]]:
    rows = (line.split() for line in out.splitlines() if line.strip()[:1].isdigit())
    return {int(r[0]): (float(r[1]), float(r[2])) for r in rows}


def test_the_least_positive_work_of_a_free_mass_reads_as_the_transcription_says(tmp_path):
    """The continuous optimum (an impulse to the mean speed, coast, free stop) does work 0.5. Costing the mean of the
    two readings, each grid's optimum is a one-interval impulse: 0 behind, twice the work ahead, the mean above 0.5
    and converging at first order. Costing the larger reading spreads the push and the readings approach each other."""

    def run(*args):
        out = subprocess.run(
            [sys.executable, str(EXAMPLES / "rod_speed_readings.py"), "--intervals", "20,40,80", *args],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=300,
        )
        assert out.returncode == 0, out.stderr[-2000:]
        return _readings(out.stdout)

    mean = run("--cost", "mean")
    for n, (ahead, behind) in mean.items():
        assert behind == pytest.approx(0.0, abs=1e-6)
        assert 0.5 < ahead / 2 < 0.5 * (1 + 3 / n)
    excess = [mean[n][0] / 2 - 0.5 for n in (20, 40, 80)]
    assert excess[1] / excess[0] == pytest.approx(0.5, abs=0.05) and excess[2] / excess[1] == pytest.approx(
        0.5, abs=0.05
    )
    larger = run("--cost", "larger")
    spreads = [(larger[n][0] - larger[n][1]) / larger[n][0] for n in (20, 40, 80)]
    assert spreads[0] > spreads[1] > spreads[2] > 0.1
