"""Planar pantograph: the paper's bound controllers on the full robot under the 1 kHz QP, in MuJoCo.

Run: python examples/pantograph_bound_template_sim.py [SECONDS]   (default 4 s: jumping in place)
"""

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy/proxsuite load: reproducible, low latency
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from wbc.sim.run import SimRequest, build  # noqa: E402

seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 4.0
# template reference, QP controller, the paper's profile (0 m/s for the first 10 s, then a ramp)
robot, controller, sim, profile, duration, source = build(SimRequest(gait="bound", profile="paper", duration_s=seconds))
log = sim.run()
touchdowns = source.touchdown_times(0)  # front virtual leg
print(f"{log.status}: {len(touchdowns)} front touch-downs in {seconds:.1f} s simulated, {log.wall_s:.1f} s wall")
print(f"QP failures {controller.failures} (fallbacks: soft {controller.soft_fallbacks}, held {controller.held})")
times = controller.times.summary()["total_us"]
print(f"controller tick: median {times['median']:.0f} us, p99 {times['p99']:.0f} us (budget 1000 us)")
