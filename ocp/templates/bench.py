"""``cursorial bench template``: wall time of the 100 s ``paper``-profile run of every template.

Medians of a few repeats (one when ``quick``), plus the simulated/wall ratio. JSON-serialisable.
"""

from __future__ import annotations

import statistics
import time

from .models import build, template_names
from .scenario import parse_profile
from .scenario import run as run_scenario


def run(quick: bool = False) -> dict:
    repeats = 1 if quick else 3
    out: dict = {"profile": "paper", "duration_s": 100.0, "repeats": repeats, "templates": {}}
    prof = parse_profile("paper")
    for name in template_names():
        model = build(name, "tuned")
        walls = []
        summary = {}
        for _ in range(repeats):
            t0 = time.perf_counter()
            res, summary = run_scenario(model, profile=prof, duration_s=100.0)
            walls.append(time.perf_counter() - t0)
        med = statistics.median(walls)
        out["templates"][name] = {
            "wall_s_median": round(med, 4),
            "sim_time_s": summary["sim_time_s"],
            "realtime_factor": round(summary["sim_time_s"] / med, 1),
            "fell": summary["fell"],
        }
    return out
