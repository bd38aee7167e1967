"""``cursorial demo [--out DIR]``: the main job on the default robot, end to end.

Stages: robot check -> template periodic orbit -> full-body OCP gait -> closed-loop simulation ->
comparison. A stage whose layer is not built yet is reported as missing, not faked.
"""

from __future__ import annotations

import argparse
import importlib
import time
from pathlib import Path

#: stage name -> "module:function" taking (out_dir: Path) and returning a dict of results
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
    from cursorial.stages import StageMissing, prepare_out

    out = prepare_out(Path(args.out))
    t0 = time.perf_counter()
    missing = []
    context: dict = {}
    for name, target in STAGES:
        module_name, func = target.split(":")
        fn = getattr(importlib.import_module(module_name), func)
        t = time.perf_counter()
        try:
            result = fn(out, context)
        except StageMissing as exc:
            missing.append(name)
            print(f"[demo] {name:<15} not built yet: {exc}")
            continue
        context[name] = result
        print(f"[demo] {name:<15} done in {time.perf_counter() - t:6.1f} s  {result.get('line', '')}")
    print(f"[demo] finished in {time.perf_counter() - t0:.1f} s; outputs in {out}")
    if missing:
        print(f"[demo] still missing: {', '.join(missing)}")
    return 0
