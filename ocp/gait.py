"""One call from a gait name and a speed to a solved, checked stride: :func:`generate`.

reference (:func:`ocp.problem.template_reference`) -> :class:`~ocp.problem.PeriodicGaitProblem` ->
initial guess (:mod:`ocp.warmstart`: ``template``, ``naive`` or a neighbour gait) -> IPOPT
(:func:`ocp.problem.solve`) -> :class:`~ocp.gaitfile.Gait`. IPOPT failures raise
:class:`ocp.problem.SolveError` (an :class:`ocp.OcpError`) with the status in the message.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ocp import OcpError
from robots.errors import choices_message

STARTS = ("template", "naive")
#: IPOPT's iteration budget for the energy objective from the smooth optimum (IPOPT's defaults): the
#: 3 m/s planar bound took 418, and 772 with a third of the power smoothing
ENERGY_MAX_ITER = 1500

#: mean forward speeds (m/s, both ends included) a stride can be asked for: 0 is a bound or gallop
#: in place; the upper end is the templates' ``const:V`` profile's. Whether the robot can run that
#: fast is IPOPT's answer (the pantograph's 12 m/s bound is infeasible), not an input error.
SPEED_RANGE_M_S = (0.0, 20.0)


def check_speed(speed_m_s: float, what: str = "speed") -> float:
    """``speed_m_s`` as a float if it is a number in :data:`SPEED_RANGE_M_S`, else :class:`OcpError`
    naming the value and the range (NaN and infinities included)."""
    lo, hi = SPEED_RANGE_M_S
    try:
        value = float(speed_m_s)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and lo <= value <= hi):
        raise OcpError(f"{what} {speed_m_s!r} m/s out of range; valid: {lo:g} to {hi:g} m/s")
    return value


def problem_options(
    gait: str,
    nodes: int | None = None,
    objective: str = "smooth",
    period: str = "fixed",
    period_bounds: tuple[float, float] = (0.5, 2.0),
    limit_margin: float | None = None,
    share_pairs: bool = False,
    force_rise_s: float | None = None,
    skim_time_s: float | None = None,
    ground_force_rise_s: float | None = None,
    stroke_margin: float | None = None,
    trunk_height_band_m: float | None = None,
    joint_acceleration_weight: float | None = None,
    impact_weight: float | None = None,
    supply_cp_weight: float | None = None,
    joint_acceleration_bound_rad_s2: float | None = None,
    touchdown_descent_m_s: tuple[float, float] | None = None,
    foot_force_bound_mg: float | None = None,
    schedule_nodes: int | None = None,
):
    """The :class:`~ocp.problem.ProblemOptions` of ``gait`` with ``nodes`` shooting intervals (None:
    the gait's own, :attr:`ocp.gaits.GaitSpec.nodes`), the ``objective`` (``smooth`` or ``energy``),
    the ``period`` (``fixed`` or ``free`` within ``period_bounds`` times the template's) and the
    ``limit_margin`` (None: the objective's), ``joint_acceleration_weight`` (None: the objective's, else its
    weights with this joint-acceleration weight), ``impact_weight`` (the weights' ``ground_dissipation``;
    None: 0), ``supply_cp_weight`` (the weights' ``constant_pressure_supply``; None: 0); an unknown gait, a
    bad count, objective, period, margin or an empty period range raises :class:`OcpError` (the minimum is
    :class:`~ocp.problem.ProblemOptions`'s) before anything is computed."""
    from dataclasses import replace

    from ocp import gaits
    from ocp.problem import ProblemOptions
    from ocp.problem.objectives import check_acceleration_weight, check_impact_weight, check_supply_cp_weight
    from ocp.problem.objectives import objective as objective_spec

    spec = gaits.get(gait)
    weights = None
    if joint_acceleration_weight is not None:  # the objective's weights with this joint-acceleration weight
        weights = replace(
            objective_spec(objective).weights, joint_acceleration=check_acceleration_weight(joint_acceleration_weight)
        )
    if impact_weight is not None:  # and with this weight on the ground's dissipation
        weights = replace(
            weights or objective_spec(objective).weights, ground_dissipation=check_impact_weight(impact_weight)
        )
    if supply_cp_weight is not None:  # and with this weight on the constant-pressure supply
        weights = replace(
            weights or objective_spec(objective).weights,
            constant_pressure_supply=check_supply_cp_weight(supply_cp_weight),
        )
    return ProblemOptions(
        nodes=spec.nodes if nodes is None else nodes,
        objective=objective,
        period=period,
        period_bounds=period_bounds,
        limit_margin=limit_margin,
        share_pairs=share_pairs,
        force_rise_s=force_rise_s,
        skim_time_s=skim_time_s,
        ground_force_rise_s=ground_force_rise_s,
        stroke_margin=stroke_margin,
        trunk_height_band_m=trunk_height_band_m,
        joint_acceleration_bound_rad_s2=joint_acceleration_bound_rad_s2,
        touchdown_descent_m_s=touchdown_descent_m_s,
        foot_force_bound_mg=foot_force_bound_mg,
        schedule_nodes=schedule_nodes,
        weights=weights,
    )


def parse_period_bounds(text: str) -> tuple[float, float]:
    """``"0.5:2"`` -> (0.5, 2.0), multiples of the template's period; else :class:`OcpError` naming it."""
    try:
        lo, hi = (float(x) for x in str(text).split(":"))
    except ValueError:
        raise OcpError(f"period bounds {text!r}: expected LOWER:UPPER in template periods, e.g. 0.5:2") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise OcpError(f"period bounds {text!r} are empty or invalid; valid: 0 < LOWER < UPPER, e.g. 0.5:2")
    return lo, hi


@dataclass
class GaitResult:
    gait: object  # ocp.gaitfile.Gait
    solution: object  # ocp.problem.GaitSolution
    problem: object  # ocp.problem.PeriodicGaitProblem


def build_problem(robot, gait: str, speed_m_s: float, reference: str = "auto", nodes: int | None = None, **options):
    """The :class:`~ocp.problem.PeriodicGaitProblem` of ``gait`` at ``speed_m_s`` for ``robot``
    (speed and node count are checked first: :func:`check_speed`, :func:`problem_options`, which
    takes ``options``: objective, period, period_bounds)."""
    from ocp.problem import PeriodicGaitProblem, template_reference

    speed_m_s = check_speed(speed_m_s)
    options = problem_options(gait, nodes, **options)
    # in place (0 m/s) too: ``auto`` tries the template orbit, else the impulse reference's stride in place
    ref = template_reference(robot, gait, speed_m_s, source=reference)
    return PeriodicGaitProblem(robot, ref, options)


def generate(
    robot,
    gait: str,
    speed_m_s: float,
    reference: str = "auto",
    start: str = "template",
    neighbour=None,
    multipliers: dict | None = None,
    nodes: int | None = None,
    progress: Callable[[int, float, float], None] | None = None,
    settings=None,
    **options,
) -> GaitResult:
    """Solve one stride. ``neighbour`` (a :class:`~ocp.gaitfile.Gait` at another speed) overrides
    ``start`` with a resampled warm start; ``multipliers`` (:func:`multipliers_of` of the neighbour's
    solution) make it a primal-dual warm start when the problems have the same structure. With
    ``reference="auto"`` a failed solve on the template orbit's stride is retried once on the impulse
    reference (``gait.meta["reference"]`` tells which one was used). ``options`` go to
    :func:`problem_options` (objective, period, period_bounds)."""
    from ocp import gaitfile, warmstart
    from ocp.problem import SolveError, SolverSettings, solve

    if start not in STARTS:
        raise OcpError(choices_message("start", start, STARTS))
    problem = build_problem(robot, gait, speed_m_s, reference, nodes, **options)
    asked = start
    warm = None
    if neighbour is not None:
        x0, start = warmstart.neighbour_guess(problem, neighbour), "neighbour"
        warm = compatible_multipliers(problem, multipliers)
        if warm is not None:
            start = "neighbour+multipliers"
    elif problem.energy:
        # the energy objective starts from the smooth objective's optimum (from the template guess, it
        # did not converge in 360 iterations on the 3 m/s bound); the smooth solve is not reported
        smooth = generate(robot, gait, speed_m_s, reference, start, None, None, nodes, None, None)
        if smooth.problem.reference.source != problem.reference.source:  # "auto" fell back to the impulse
            problem = build_problem(robot, gait, speed_m_s, smooth.problem.reference.source, nodes, **options)
        arrays = smooth.problem.unpack(smooth.solution.x)
        x0, start = problem.pack(**arrays, period_s=smooth.gait.period_s), "smooth optimum"
    elif start == "template":
        x0 = warmstart.template_guess(problem)
    else:
        x0 = warmstart.naive_guess(problem)
    if problem.energy and settings is None:
        kwargs = {"max_iter": ENERGY_MAX_ITER}
        settings = SolverSettings.for_start(start, **kwargs) if warm is not None else SolverSettings(**kwargs)
    try:
        solution = solve(problem, x0, settings or SolverSettings.for_start(start), progress, start, warm)
    except SolveError as exc:
        if reference != "auto" or problem.reference.source != "template":
            raise
        # "auto": the template orbit's stride may not suit the robot; retry on the impulse reference
        result = generate(
            robot, gait, speed_m_s, "impulse", asked, neighbour, multipliers, nodes, progress, settings, **options
        )
        result.gait.meta["reference_note"] = (
            f"impulse reference: the OCP on the {gait} template orbit's stride did not solve ({exc})"
        )
        return result
    return GaitResult(gaitfile.from_solution(solution), solution, problem)


def multipliers_of(solution) -> dict:
    """What a primal-dual warm start of a same-structure problem needs from ``solution``."""
    return {
        "lam_x": solution.lam_x,
        "lam_g": solution.lam_g,
        "contact": solution.problem.contact,
        "structure": repr(solution.problem.structure_key),
    }


def compatible_multipliers(problem, multipliers: dict | None):
    """``(lam_x, lam_g)`` if ``multipliers`` come from a problem of the same structure and schedule."""
    if not multipliers:
        return None
    same = (
        multipliers.get("structure") == repr(problem.structure_key)
        and multipliers["contact"].shape == problem.contact.shape
        and bool((multipliers["contact"] == problem.contact).all())
        and multipliers["lam_x"].size == problem.nw
        and multipliers["lam_g"].size == problem.g.shape[0]
    )
    return (multipliers["lam_x"], multipliers["lam_g"]) if same else None
