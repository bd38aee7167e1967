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


def problem_options(gait: str, nodes: int | None = None):
    """The :class:`~ocp.problem.ProblemOptions` of ``gait`` with ``nodes`` shooting intervals (None:
    the gait's own, :attr:`ocp.gaits.GaitSpec.nodes`); an unknown gait or a bad count raises
    :class:`OcpError` (the minimum is :class:`~ocp.problem.ProblemOptions`'s) before anything is computed."""
    from ocp import gaits
    from ocp.problem import ProblemOptions

    spec = gaits.get(gait)
    return ProblemOptions(nodes=spec.nodes if nodes is None else nodes)


@dataclass
class GaitResult:
    gait: object  # ocp.gaitfile.Gait
    solution: object  # ocp.problem.GaitSolution
    problem: object  # ocp.problem.PeriodicGaitProblem


def build_problem(robot, gait: str, speed_m_s: float, reference: str = "auto", nodes: int | None = None):
    """The :class:`~ocp.problem.PeriodicGaitProblem` of ``gait`` at ``speed_m_s`` for ``robot``
    (speed and node count are checked first: :func:`check_speed`, :func:`problem_options`)."""
    from ocp import gaits
    from ocp.problem import PeriodicGaitProblem, template_reference

    speed_m_s = check_speed(speed_m_s)
    options = problem_options(gait, nodes)
    if speed_m_s == 0.0 and reference in ("auto", "impulse"):
        # in place only the template orbit can give the stride: the impulse reference needs a speed > 0
        if reference == "impulse":
            raise OcpError(
                f"the impulse reference needs a speed > 0 m/s; a {gait} in place (0 m/s) takes reference "
                "'template' or 'auto'"
            )
        if gaits.get(gait).template is None:
            raise OcpError(
                f"no {gait} in place (0 m/s): the impulse reference needs a speed > 0 m/s and the {gait} has no "
                f"template (templates: {', '.join(gaits.with_template())})"
            )
        try:
            ref = template_reference(robot, gait, speed_m_s, source="template")
        except OcpError as exc:
            raise OcpError(
                f"no {gait} in place (0 m/s) for {robot.name}: the impulse reference needs a speed > 0 m/s, and {exc}"
            ) from None
    else:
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
) -> GaitResult:
    """Solve one stride. ``neighbour`` (a :class:`~ocp.gaitfile.Gait` at another speed) overrides
    ``start`` with a resampled warm start; ``multipliers`` (:func:`multipliers_of` of the neighbour's
    solution) make it a primal-dual warm start when the problems have the same structure. With
    ``reference="auto"`` a failed solve on the template orbit's stride is retried once on the impulse
    reference (``gait.meta["reference"]`` tells which one was used)."""
    from ocp import gaitfile, warmstart
    from ocp.problem import SolveError, SolverSettings, solve

    if start not in STARTS:
        raise OcpError(choices_message("start", start, STARTS))
    problem = build_problem(robot, gait, speed_m_s, reference, nodes)
    warm = None
    if neighbour is not None:
        x0, start = warmstart.neighbour_guess(problem, neighbour), "neighbour"
        warm = compatible_multipliers(problem, multipliers)
        if warm is not None:
            start = "neighbour+multipliers"
    elif start == "template":
        x0 = warmstart.template_guess(problem)
    else:
        x0 = warmstart.naive_guess(problem)
    try:
        solution = solve(problem, x0, settings or SolverSettings.for_start(start), progress, start, warm)
    except SolveError as exc:
        if reference != "auto" or problem.reference.source != "template":
            raise
        # "auto": the template orbit's stride may not suit the robot; retry on the impulse reference
        result = generate(robot, gait, speed_m_s, "impulse", start, neighbour, multipliers, nodes, progress, settings)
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
