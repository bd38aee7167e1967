"""``cursorial bench ocp``: wall times and IPOPT iterations of the periodic gait OCP (JSON-ready dict).

Cases (pantograph, planar root, impulse reference so the numbers do not depend on the template
engine): bound at 3 m/s from the template start and from the naive start (standing pose, zero
forces), their iteration ratio and objectives; the template start uses its own IPOPT options
(``ipopt_options``, :data:`ocp.problem.solve.PRIMAL_WARM_START_OPTIONS`), the naive start IPOPT's
defaults; gallop at 3 m/s from the template start; a primal-dual neighbour
warm start (bound 3.25 m/s from the solved 3 m/s). ``solve_wall_s`` is IPOPT's run (median over
repeats); ``problem_build_s`` and ``solver_build_s`` the one-time construction (the IPOPT solver is
cached per problem structure, so every later speed and repeat skips it); ``first_solve_total_s`` the
three together for the first solve in a fresh process, ``first_build_s`` the two builds, ``build_cache``
whether they read the on-disk build cache (:mod:`ocp.problem.build_cache`: ``hit``, ``miss``, ``partial``,
``off``); ``derivatives`` how the default solve evaluated the NLP's derivatives (``compiled``: a compiled
library was in the cache for the problem's structure and rows, which the default ``compiled="auto"`` then
uses; ``virtual machine`` otherwise: :mod:`ocp.problem.compiled_nlp`). ``guess_s`` builds the initial guess (IK and
the per-node QPs for the template start), ``guess_plus_solve_s`` adds it to ``solve_wall_s``;
``guess_objective`` and ``guess_violation`` (largest violation per constraint block, those above 1e-9) describe it.
``bound_3_optimum_as_primal_start_iterations``: IPOPT restarted at the bound's own optimum without
multipliers, the floor of any primal start (template or naive) under those options;
``bound_3_naive_under_template_options_iterations``: the naive start under the template start's options,
and ``template_over_naive_iterations_same_options`` the ratio with both starts on those options (the
naive start gains from them too). ``template_start``
says what the template start is made of: how its swing legs are planned and that it carries no
multipliers (IPOPT initialises them itself).
"""

from __future__ import annotations

import statistics
import time


def _cache_state(problem) -> str:
    """``hit`` when the problem's node functions and their derivatives came from the build cache
    (:mod:`ocp.problem.build_cache`), ``miss`` when built here (and stored), ``off`` when the cache is off."""
    from ocp.problem import build_cache

    if not build_cache.enabled():
        return "off"
    # derivatives_cache_hit is None when the derivatives came from this process's own cache (a problem of the
    # same structure built before)
    hits = [problem.build_cache_hit] + [x for x in (problem.derivatives_cache_hit,) if x is not None]
    return "hit" if all(hits) else "partial" if any(hits) else "miss"


def _case(robot, gait: str, speed: float, start: str, repeats: int) -> dict:
    from ocp import warmstart
    from ocp.gait import build_problem
    from ocp.problem import SolverSettings, solve

    t0 = time.perf_counter()
    problem = build_problem(robot, gait, speed, reference="impulse")
    problem_s = time.perf_counter() - t0
    guess = warmstart.template_guess if start == "template" else warmstart.naive_guess
    settings = SolverSettings.for_start(start)
    walls, iters, builds, guesses = [], [], [], []
    solution = None
    for _ in range(repeats):
        t1 = time.perf_counter()
        x0 = guess(problem)
        guesses.append(time.perf_counter() - t1)
        solution = solve(problem, x0, settings, start=start)
        walls.append(solution.wall_s)
        iters.append(solution.iterations)
        builds.append(solution.build_s)
    residuals = problem.residuals(x0)
    return {
        "gait": gait,
        "speed_m_s": speed,
        "start": start,
        "status": solution.status,
        "iterations": int(statistics.median(iters)),
        "solve_wall_s": round(statistics.median(walls), 3),
        "problem_build_s": round(problem_s, 3),
        "solver_build_s": round(max(builds), 3),
        "first_solve_total_s": round(problem_s + builds[0] + walls[0], 3),
        "first_build_s": round(problem_s + builds[0], 3),
        "build_cache": _cache_state(problem),
        "derivatives": solution.derivatives,
        "reference": problem.reference.source,
        "objective": float(f"{solution.objective:.10g}"),
        "guess_s": round(statistics.median(guesses), 3),
        "guess_plus_solve_s": round(statistics.median(guesses) + statistics.median(walls), 3),
        "guess_objective": float(f"{problem.objective(x0):.4g}"),
        "guess_violation": {k: float(f"{v:.2g}") for k, v in residuals.items() if v > 1e-9},
        "ipopt_options": dict(settings.extra),
        "solution": solution,
    }


def solve_case(robot_name: str, root: str, gait: str, speed_m_s: float) -> dict:
    """One solve of ``gait`` at ``speed_m_s`` on ``robot_name`` (impulse reference, template start):
    IPOPT's wall time and iterations, the one-time builds, the problem's size (what ``cursorial bench
    --peers`` sets against Crocoddyl's FDDP). The default solve (``solve_wall_s``) is the user's default,
    ``compiled="auto"``: ``derivatives`` says whether it found compiled derivatives in the cache.
    ``compiled_*`` the same solve with them compiled (``compiled="always"``; ``compiled_build_s`` includes
    compiling them when the cache lacks them, so every later default solve of the structure uses them),
    ``vm_*`` with CasADi's virtual machine (``compiled="never"``: a fresh cache's default)."""
    import robots
    from ocp import warmstart
    from ocp.problem import SolverSettings, solve

    case = _case(robots.load(robot_name, root), gait, speed_m_s, "template", 1)
    solution = case.pop("solution")
    case.pop("guess_violation")
    # the same solve with the derivatives compiled (ocp.problem.compiled_nlp; compiled on the first call
    # in a fresh cache, loaded afterwards): what the solve costs once its functions are machine code
    problem = solution.problem
    compiled = solve(
        problem,
        warmstart.template_guess(problem),
        SolverSettings.for_start("template", compiled="always"),
        start="template",
    )
    vm = solve(
        problem,
        warmstart.template_guess(problem),
        SolverSettings.for_start("template", compiled="never"),
        start="template",
    )
    case.update(
        {
            "compiled_solve_wall_s": round(compiled.wall_s, 3),
            "compiled_iterations": int(compiled.iterations),
            "compiled_build_s": round(compiled.build_s, 3),
            "compiled_objective_rel_diff": float(f"{abs(compiled.objective / solution.objective - 1.0):.2g}"),
            "compiled_derivatives": compiled.derivatives,
            "vm_solve_wall_s": round(vm.wall_s, 3),
            "vm_iterations": int(vm.iterations),
            "vm_objective_rel_diff": float(f"{abs(vm.objective / solution.objective - 1.0):.2g}"),
        }
    )
    case.update(
        {"robot": robot_name, "root": root, "nodes": int(solution.problem.N), "variables": int(solution.x.size)}
    )
    return case


def _optimum_as_primal_start(solution) -> dict:
    """IPOPT's iterations when started at the solved optimum itself without its multipliers, under the
    template start's options and under IPOPT's defaults: the fewest any primal guess can need."""
    from ocp.problem import SolverSettings, solve

    out = {}
    for start in ("template", "naive"):
        again = solve(solution.problem, solution.x, SolverSettings.for_start(start), start=start)
        out["template_options" if start == "template" else "ipopt_defaults"] = again.iterations
    return out


def _naive_under_template_options(problem) -> int:
    """IPOPT's iterations from the naive start under the template start's options: the two starts
    compared under one set of options (the naive start itself keeps IPOPT's usual barrier)."""
    from ocp import warmstart
    from ocp.problem import SolverSettings, solve

    settings = SolverSettings.for_start("template")
    return solve(problem, warmstart.naive_guess(problem), settings, start="naive").iterations


def run(quick: bool = False) -> dict:
    import robots
    from ocp import gaitfile
    from ocp.gait import generate, multipliers_of

    repeats = 1 if quick else 3
    robot = robots.load("pantograph", "planar")
    bound_t = _case(robot, "bound", 3.0, "template", repeats)
    bound_n = _case(robot, "bound", 3.0, "naive", repeats)
    gallop_t = _case(robot, "gallop", 3.0, "template", repeats)
    seed = bound_t["solution"]
    near = generate(
        robot,
        "bound",
        3.25,
        reference="impulse",
        neighbour=gaitfile.from_solution(seed),
        multipliers=multipliers_of(seed),
    )
    check = gaitfile.check(gaitfile.from_solution(seed), robot)
    floor = _optimum_as_primal_start(seed)
    out = {}
    for name, case in (("bound_3_template", bound_t), ("bound_3_naive", bound_n), ("gallop_3_template", gallop_t)):
        case = dict(case)
        case.pop("solution")
        out[name] = case
    out["template_over_naive_iterations"] = round(bound_t["iterations"] / max(bound_n["iterations"], 1), 3)
    out["template_over_naive_guess_plus_solve_s"] = round(
        bound_t["guess_plus_solve_s"] / max(bound_n["guess_plus_solve_s"], 1e-9), 3
    )
    out["template_naive_objective_rel_diff"] = float(
        f"{abs(bound_t['objective'] - bound_n['objective']) / abs(bound_n['objective']):.2g}"
    )
    out["bound_3.25_from_3_primal_dual"] = {
        "start": near.solution.start,
        "status": near.solution.status,
        "iterations": near.solution.iterations,
        "solve_wall_s": round(near.solution.wall_s, 3),
    }
    out["bound_3_optimum_as_primal_start_iterations"] = floor
    naive_same = _naive_under_template_options(seed.problem)
    out["bound_3_naive_under_template_options_iterations"] = naive_same
    out["template_over_naive_iterations_same_options"] = round(bound_t["iterations"] / max(naive_same, 1), 3)
    out["template_start"] = {
        "swing_legs": "least joint acceleration above the clearance (ocp.warmstart.min_acceleration_swings)",
        "multipliers": "none: IPOPT's least-squares equality multipliers, bound multipliers mu / slack",
    }
    out["bound_3_check"] = {k: float(f"{v:.3g}") for k, v in check.items()}
    out["repeats"] = repeats
    out["targets"] = {
        "bound_3_template_solve_wall_s_max": 5.0,
        "gallop_3_template_solve_wall_s_max": 15.0,
        "template_over_naive_iterations_max": 0.5,
    }
    return out
