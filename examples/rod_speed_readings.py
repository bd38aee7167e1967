"""Why the two one-sided readings of a least-energy gait's power cannot agree on a practical grid.

The OCP's semi-implicit Euler turns each node's effort u_k into the velocity change v_k -> v_k+1, so u_k's power
has two integrator-consistent readings: u_k v_k+1 ("ahead") and u_k v_k ("behind"); their mean is the work
(docs/gaits.md, "Grid convergence and the two readings"). This script solves the smallest case in closed
conditions: a free unit mass moved by D = 1 in T = 1, from rest to rest, on N intervals, with the least positive work
(negative work free, as on a leg in swing). The continuous problem's optimum is an impulse to the mean speed, a coast
and a free stop (work m D^2 / (2 T^2) = 0.5): grid-scale on every grid.

  --cost mean     the mean of the two readings' positive parts (the project's `energy` objective)
  --cost larger   the larger of the two on each node
  --rate R        also bound the effort's rate, |u_k+1 - u_k| <= R dt (a hydraulic force-rise limit)

Run: python examples/rod_speed_readings.py [--cost mean|larger] [--rate R] [--intervals 20,40,80]
     (a few seconds; IPOPT from CasADi)
"""

import argparse

import casadi as ca
import numpy as np


def least_positive_work(intervals: int, cost: str, rate: float | None) -> tuple[float, float]:
    """The two readings (ahead, behind) of the optimum's positive work on `intervals` intervals."""
    dt = 1.0 / intervals
    opti = ca.Opti()
    u, v, x = opti.variable(intervals), opti.variable(intervals + 1), opti.variable(intervals + 1)
    ahead, behind = opti.variable(intervals), opti.variable(intervals)  # epigraphs of the positive parts
    opti.subject_to([x[0] == 0, v[0] == 0, x[-1] == 1, v[-1] == 0])
    opti.subject_to(v[1:] == v[:-1] + dt * u)
    opti.subject_to(x[1:] == x[:-1] + dt * v[1:])
    opti.subject_to([ahead >= u * v[1:], ahead >= 0, behind >= u * v[:-1], behind >= 0])
    if rate is not None:  # the effort starts and ends at rest, and changes at most rate dt per interval
        steps = ca.vertcat(u[0], u[1:] - u[:-1], u[-1])
        opti.subject_to(opti.bounded(-rate * dt, steps, rate * dt))
    if cost == "mean":
        work = dt * ca.sum1(ahead + behind) / 2
    else:
        larger = opti.variable(intervals)
        opti.subject_to([larger >= ahead, larger >= behind])
        work = dt * ca.sum1(larger)
    opti.minimize(work + 1e-6 * dt * ca.sumsqr(u))
    opti.set_initial(v, 1.0)
    opti.set_initial(x, np.linspace(0.0, 1.0, intervals + 1))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-10})
    solution = opti.solve()
    uu, vv = solution.value(u), solution.value(v)
    return dt * np.maximum(uu * vv[1:], 0).sum(), dt * np.maximum(uu * vv[:-1], 0).sum()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cost", choices=("mean", "larger"), default="mean")
    parser.add_argument("--rate", type=float, default=None, help="effort rate bound (force per time), default none")
    parser.add_argument("--intervals", default="20,40,80,160,320,640", help="grids, comma-separated")
    args = parser.parse_args()
    print(f"cost {args.cost}, rate bound {args.rate}; the continuous optimum's work is 0.5")
    print("intervals  ahead   behind  mean    spread (ahead - behind) / ahead")
    for intervals in (int(n) for n in args.intervals.split(",")):
        a, b = least_positive_work(intervals, args.cost, args.rate)
        print(f"{intervals:9d}  {a:.4f}  {b:.4f}  {(a + b) / 2:.4f}  {100 * (a - b) / a:5.1f} %")


if __name__ == "__main__":
    main()
