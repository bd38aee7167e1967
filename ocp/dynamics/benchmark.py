"""Build and evaluation timings of the SX dynamics against Pinocchio, printed as JSON.

python -m ocp.dynamics.benchmark --robot solo12 --root free
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pinocchio as pin

from ocp.dynamics.symbolic_dynamics import SymbolicDynamics


def median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn`` (s)."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples))


def benchmark(model: pin.Model, repeats: int = 2000, frame: str | None = None) -> dict[str, object]:
    """Seconds to build the Functions, instruction counts, and median call times (s) vs Pinocchio."""
    start = time.perf_counter()
    dyn = SymbolicDynamics(model)
    build_s = time.perf_counter() - start
    frame = frame or dyn.frame_names[-1]
    start = time.perf_counter()
    jacobian = dyn.frame_jacobian(frame)
    frame_build_s = time.perf_counter() - start
    data = model.createData()
    rng = np.random.default_rng(0)
    lower = np.maximum(model.lowerPositionLimit, -1.0)
    upper = np.minimum(model.upperPositionLimit, 1.0)
    q = pin.randomConfiguration(model, lower, upper)
    v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
    fid = next(i for i, f in enumerate(model.frames) if f.name == frame)  # the first of a name, as the tree's

    def pin_jacobian() -> None:
        pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)

    return {
        "nq": model.nq,
        "nv": model.nv,
        "build_s": build_s,
        "frame_jacobian_build_s": frame_build_s,
        "instructions": {
            "rnea": dyn.rnea.n_instructions(),
            "mass_matrix": dyn.mass_matrix.n_instructions(),
            "frame_jacobian": jacobian.n_instructions(),
        },
        "median_call_s": {
            "casadi_rnea": median_seconds(lambda: dyn.rnea(q, v, a), repeats),
            "pin_rnea": median_seconds(lambda: pin.rnea(model, data, q, v, a), repeats),
            "casadi_mass_matrix": median_seconds(lambda: dyn.mass_matrix(q), repeats),
            "pin_crba": median_seconds(lambda: pin.crba(model, data, q), repeats),
            "casadi_frame_jacobian": median_seconds(lambda: jacobian(q), repeats),
            "pin_frame_jacobian": median_seconds(pin_jacobian, repeats),
        },
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="solo12")
    parser.add_argument("--root", default="free", help="planar | free (as robots.load)")
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args(argv)
    import robots

    model = robots.load(args.robot, root=args.root).model
    result = {"robot": args.robot, "root": args.root, **benchmark(model, args.repeats)}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
