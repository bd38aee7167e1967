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
