"""``cursorial demo [--out DIR]``: the main job on the default robot, end to end.

The pantograph on rails (planar root), bound at 3 m/s then the rotary gallop at 3 m/s: robot check
-> template periodic orbit -> full-body OCP gait -> closed-loop MuJoCo simulation -> comparison
(:mod:`cursorial.compare`). Writes ``DIR/report.md`` (plots embedded), ``DIR/demo.json`` and one
folder per gait (``compare.json``, ``table.md``, PNGs, ``orbit.*``, ``gait.npz``, ``sim/``), all or
nothing: the work happens in a temporary folder beside DIR, renamed on success. A source that does
not work yet (no orbit, a failed solve, a fall) is reported as such in the report, not faked.
"""

from __future__ import annotations

import argparse
import importlib
import time
from pathlib import Path

#: stage name -> "module:function" taking (out_dir: Path, context: dict) and returning a dict
STAGES = (
    ("robots", "cursorial.stages:robots_stage"),
    ("template orbit", "cursorial.stages:template_stage"),
    ("OCP gait", "cursorial.stages:ocp_stage"),
    ("closed loop", "cursorial.stages:sim_stage"),
    ("comparison", "cursorial.stages:compare_stage"),
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job end to end on the pantograph (bound, then gallop)")
    p.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from cursorial.compare import headline, jsonable
    from cursorial.report import summary_screen, write_report
    from cursorial.stages import StagedOutput
    from robots.files import atomic_write_json

    staged = StagedOutput(Path(args.out)).check()
    try:
        out = staged.tmp
        t0 = time.perf_counter()
        context: dict = {}
        timings: dict = {}
        for name, target in STAGES:
            module_name, func = target.split(":")
            fn = getattr(importlib.import_module(module_name), func)
            t = time.perf_counter()
            result = fn(out, context)
            timings[name] = time.perf_counter() - t
            context[name] = result
            print(f"[demo] {name:<15} done in {timings[name]:6.1f} s  {result.get('line', '')}", flush=True)
        wall = time.perf_counter() - t0
        timings["total_s"] = wall
        runs = list(context.get("runs", {}).values())
        write_report(out, runs, "cursorial demo: template vs full body vs closed loop", timings)
        demo = {
            "wall_s": round(wall, 1),
            "stages_s": {k: round(v, 1) for k, v in timings.items()},
            "gaits": {r.gait: {"speed_m_s": r.speed_m_s, "status": r.status, "headline": headline(r)} for r in runs},
        }
        atomic_write_json(out / "demo.json", jsonable(demo))
        final = staged.commit()
    except BaseException:
        staged.discard()
        raise
    print(summary_screen(runs, final, wall))
    return 0
