"""Planar pantograph bound at 3 m/s: build the periodic OCP, solve it with IPOPT, check and save it.

Run: python examples/pantograph_bound_ocp.py [OUT.npz]   (about 5 s; the gait file goes to OUT.npz)
"""

import sys

import robots
from ocp import gaitfile, warmstart
from ocp.gait import build_problem
from ocp.problem import solve

robot = robots.load("pantograph", root="planar")  # trunk on rails: x, z, pitch
problem = build_problem(robot, "bound", speed_m_s=3.0)  # reference stride -> contact schedule -> NLP
print("problem:", problem.counts())  # inspectable before solving
solution = solve(problem, warmstart.template_guess(problem), start="template")
print(f"IPOPT {solution.status}: {solution.iterations} iterations, {solution.wall_s:.2f} s")

gait = gaitfile.from_solution(solution)
residuals = gaitfile.check(gait, robot)  # independent Pinocchio check
print(f"dynamics residual {residuals['dynamics_rel']:.1e} of max |tau| {residuals['max_generalised_force']:.0f} N")
print("failed checks:", gaitfile.failures(residuals) or "none")
node = gait.node(10)  # what the whole-body controller reads at node 10
print(f"node 10: phase {node['phase']:.3f}, feet in stance {node['contact'].tolist()}, u (N) {node['u'].round(0)}")
if len(sys.argv) > 1:
    print("wrote", gaitfile.save(gait, sys.argv[1]))
