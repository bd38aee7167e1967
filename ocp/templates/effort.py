"""A template's stance effort on a robot's legs, and the fit that keeps it inside the actuator limits.

Froude similarity (:func:`.robot.scale_template`) preserves forces per body weight, not what a
robot's legs can push: solo12's Froude-scaled bound asks its knees for 1.2-1.3 times their 2.7 N m
along its stance (the hydraulic pantograph's for 0.32 of its cylinders' force). The *stance effort*
of a template on a robot is the largest actuator command over the stance samples of a template run,
each divided by that actuator's limit: a stance leg of length ``l`` at angle ``phi`` to the trunk puts
its robot feet at ``hip + l (sin phi, -cos phi)`` in the trunk's sagittal plane (solved by inverse
kinematics, the lateral foot offset of the standing pose kept), and the actuator commands ``u`` that
hold the template's ground force ``f`` there solve ``B(q) u = J(q)^T f`` on the leg joints (joint
motors: ``u = J^T f``; cylinders: their forces through ``B = (ds/dq)^T``).

:func:`fit_to_limits` is one rule for every robot: if the effort of the similar template is within
:data:`EFFORT_TARGET`, it is returned unchanged (the pantograph). Otherwise the template is moved along
one *relief* path, ``s`` from 0 to 1: its legs lengthen from the robot's rest length towards the
longest rest length whose stroke (``max_length_m``, plus a quarter stroke of overrun) stays within
the leg's reach (the straightest knee: the knee's moment arm about the foot-to-hip line shrinks as the
leg straightens, so an axial force costs less torque), the apex set-point with them, and the
stance springs soften to ``1 - s / 2`` of their stiffness (a longer stance carries the stride's weight
at a lower peak force; dampers at the same damping ratio). The first ``s`` on a grid of
:data:`RELIEF_STEPS` whose template runs without falling with an effort within the target is taken;
if none is, the one with the least effort (a warning says so). A similar template that falls in its
own evaluation run (:func:`evaluation_run`) is returned as it is, with a warning.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from robots.description import LEG_ORDER

from .params import TemplateModel

log = logging.getLogger("cursorial.templates")

#: the stance effort (largest |u| / limit) a fitted template may ask of a robot's actuators: the rest
#: is the closed loop's (impacts, the legs' own mass and the tracking errors the QP corrects)
EFFORT_TARGET = 0.95
#: relief values tried, in order (0: the similar template)
RELIEF_STEPS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: the evaluation run: from rest in place, then a ramp at the paper's acceleration (0.125 m/s^2: an
#: acceleration is unchanged by Froude scaling) to a Froude number (v^2 / (g l0)) of this, held
EVALUATION_FROUDE = 0.45
#: the evaluation run's in-place and hold times and the settling time whose stance samples are
#: left out (s, scaled by sqrt(l0 / 0.6 m); the start from rest drops the body from its apex set-point)
_IN_PLACE_S, _HOLD_S, _SETTLE_S = 4.0, 3.0, 2.0
#: stance samples every this many template ticks (1 ms each)
_SAMPLE_TICKS = 20


@dataclass(frozen=True)
class EffortFit:
    """What :func:`fit_to_limits` did: the similar template's stance effort, the fitted one's, the
    relief ``s`` taken, the fitted leg rest length (m) and stiffness factor, and the longest rest
    length (m) the relief path leads to (the similar template's when no relief was needed)."""

    similar_effort: float
    fitted_effort: float
    relief: float
    rest_length_m: float
    stiffness_factor: float
    longest_rest_m: float

    @property
    def changed(self) -> bool:
        return self.relief > 0.0


def evaluation_run(model: TemplateModel):
    """The template's run the stance effort is measured on (a :class:`.engine.SimResult` with log):
    from rest, in place, a ramp to the speed of Froude number :data:`EVALUATION_FROUDE`, held."""
    from .controller import TemplateController
    from .engine import TemplateEngine
    from .scenario import PAPER_ACCEL_M_S2, const_profile, initial_state

    l0 = model.legs[0].rest_length_m
    ts = math.sqrt(l0 / 0.6)
    speed = math.sqrt(EVALUATION_FROUDE * model.body.gravity_m_s2 * l0)
    prof = const_profile(speed, accel_m_s2=PAPER_ACCEL_M_S2, in_place_s=_IN_PLACE_S * ts)
    duration = prof.ramp_end_s + _HOLD_S * ts
    engine = TemplateEngine(model)
    return engine.simulate(TemplateController(model), initial_state(model, 0.0), duration, prof.speed, log=True)


def _level_stand(robot, model: TemplateModel):
    """``(pinocchio model, data, q, robot_feet)``: the robot standing with its trunk level (frames
    placed), and per template leg of ``model`` the indices of its robot feet."""
    import pinocchio as pin

    pm, data = robot.model, robot.model.createData()
    q = robot.q_standing.copy()
    robot.root_kind.set_pitch(q, 0.0)
    pin.framesForwardKinematics(pm, data, q)
    legs_of = model.robot_legs or {}
    return pm, data, q, [[LEG_ORDER.index(n) for n in legs_of.get(leg.name, ())] for leg in model.legs]


def stance_effort(robot, model: TemplateModel, result=None, from_s: float | None = None) -> float:
    """Largest |u| / limit over the actuators and the stance samples of ``result`` (default: the
    :func:`evaluation_run` of ``model``, from its settle time on); see the module docstring. inf if
    the run fell."""
    import pinocchio as pin

    if result is None:
        result = evaluation_run(model)
        from_s = _SETTLE_S * math.sqrt(model.legs[0].rest_length_m / 0.6)
    if result.fell:
        return math.inf
    L = result.log
    pm, data, q, robot_feet = _level_stand(robot, model)
    nrv = robot.state_map.n_root_v
    feet, hips = robot.foot_frame_ids, robot.hip_frame_ids
    lim = robot.limits
    # the standing feet's lateral offsets from their hips, in the trunk frame
    lateral = [float(data.oMf[f].translation[1] - data.oMf[h].translation[1]) for f, h in zip(feet, hips, strict=True)]
    worst = 0.0
    t = L["t"]
    contact = L["contact"] > 0.5
    start = 0 if from_s is None else int(np.searchsorted(t, from_s))
    for k in range(start, len(t), _SAMPLE_TICKS):
        if not contact[k].any():
            continue
        th = float(L["pitch"][k])
        c, s = math.cos(th), math.sin(th)
        robot.root_kind.set_pitch(q, th)
        pin.framesForwardKinematics(pm, data, q)
        targets = np.array([data.oMf[f].translation for f in feet])
        forces = np.zeros((len(feet), 3))
        for j, leg in enumerate(model.legs):
            if not contact[k, j] or not robot_feet[j]:
                continue
            rx, rz = leg.hip_x_m * c + leg.hip_z_m * s, leg.hip_z_m * c - leg.hip_x_m * s
            dx, dz = float(L["x"][k] + rx - L["foot_x"][k, j]), float(L["z"][k] + rz)  # foot -> hip, world
            share = 1.0 / len(robot_feet[j])
            for i in robot_feet[j]:
                hip = data.oMf[hips[i]].translation
                targets[i] = (hip[0] - dx, hip[1] + lateral[i], hip[2] - dz)
                forces[i] = (share * L["force_x"][k, j], 0.0, share * L["force_z"][k, j])
        q = robot.feet_inverse_kinematics(q, targets)
        robot.update_kinematics(q, data)
        tau = np.zeros(pm.nv)
        for i, fid in enumerate(feet):
            if forces[i].any():
                tau += pin.getFrameJacobian(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3].T @ forces[i]
        B = robot.actuation_matrix(q, data)
        u = np.linalg.lstsq(B[nrv:], tau[nrv:], rcond=None)[0]
        ratio = np.where(u >= 0.0, u / lim.force_max, u / lim.force_min)
        worst = max(worst, float(ratio.max()))
    return worst


def leg_reach_m(robot) -> float:
    """The shortest of the legs' reaches (m): the longest hip-to-foot distance on the way from the
    standing pose, feet straight below their hips, to twice the rest length (inverse kinematics
    warm-started step by step, so the knees straighten the way they are bent)."""
    import pinocchio as pin

    pm, data = robot.model, robot.model.createData()
    q = robot.q_standing.copy()
    robot.root_kind.set_pitch(q, 0.0)
    pin.framesForwardKinematics(pm, data, q)
    feet, hips = robot.foot_frame_ids, robot.hip_frame_ids
    base = np.array([data.oMf[h].translation for h in hips])
    base[:, 1] = [data.oMf[f].translation[1] for f in feet]
    l0 = robot.leg_rest_length_m
    reach = np.zeros(len(feet))
    for length in np.linspace(l0, 2.0 * l0, 26):
        q = robot.feet_inverse_kinematics(q, base - (0.0, 0.0, length))
        pin.framesForwardKinematics(pm, data, q)
        dist = [
            np.linalg.norm(data.oMf[f].translation - data.oMf[h].translation) for f, h in zip(feet, hips, strict=True)
        ]
        reach = np.maximum(reach, dist)
    return float(reach.min())


def relieved(model: TemplateModel, s: float, longest_rest_m: float) -> TemplateModel:
    """``model`` moved ``s`` (0 to 1) along the relief path (see the module docstring)."""
    if s == 0.0:
        return model
    l0 = model.legs[0].rest_length_m
    rest = l0 + s * max(longest_rest_m - l0, 0.0)
    kf = 1.0 - 0.5 * s
    legs = tuple(
        replace(
            leg,
            stiffness_n_per_m=leg.stiffness_n_per_m * kf,
            damping_n_s_per_m=leg.damping_n_s_per_m * math.sqrt(kf),
            rest_length_m=rest,
            max_length_m=rest + (leg.max_length_m - leg.rest_length_m),
        )
        for leg in model.legs
    )
    control = replace(model.control, apex_height_m=model.control.apex_height_m * rest / l0)
    return replace(model, legs=legs, control=control)


#: fits made in this process, by their cache key (a fit runs the template a few times)
_FITS: dict[str, tuple[TemplateModel, EffortFit]] = {}
#: bump when what a cached fit holds changes (invalidates the fits on disk)
FIT_CACHE_VERSION = "1"


def fit_key(model: TemplateModel, robot, target: float) -> str:
    """The fit's cache key: a digest of everything :func:`_fit` reads. The robot (its Pinocchio
    model, root, frames, standing pose, leg rest length, actuation and limits), the template (its
    parameters, the name and preset included), the target, and the source of the fit
    and of the template run it evaluates (every module of ``ocp.templates``)."""
    import pinocchio as pin

    from .digest import canonical, templates_digest

    return templates_digest(FIT_CACHE_VERSION, pin.__version__, robot.digest(), repr((float(target), canonical(model))))


def fit_to_limits(model: TemplateModel, robot, target: float = EFFORT_TARGET) -> tuple[TemplateModel, EffortFit]:
    """``model`` (a template fitted to ``robot`` by similarity) made realisable by ``robot``'s legs:
    the first relief whose stance effort is within ``target`` (see the module docstring).

    A fit costs a few template runs (2-3 s per template on the pantograph), so its outcome (the
    efforts, the relief and the reach it was taken towards: the fitted template is
    :func:`relieved` of ``model`` again) is cached in the project's cache
    (:func:`robots.cache.cache_dir`, ``template_fit/KEY.json``, :func:`fit_key`), shared by every
    process, and in this process."""
    key = fit_key(model, robot, target)
    if key not in _FITS:
        path = _fits_dir() / f"{key}.json"
        fit = _load_fit(path, model)
        if fit is None:
            fit = _fit(model, robot, target)
            _store_fit(path, fit[1])
        _warn(model, robot, target, fit[1])
        _FITS[key] = fit
    return _FITS[key]


def _warn(model: TemplateModel, robot, target: float, fit: EffortFit) -> None:
    if math.isinf(fit.similar_effort):
        log.warning("%s on %s: the similar template falls in its evaluation run; left unfitted", model.name, robot.name)
    elif fit.fitted_effort > target:
        log.warning(
            "%s on %s: no relieved template keeps the stance effort within %.2f (similar: %.2f, best: %.2f)",
            model.name,
            robot.name,
            target,
            fit.similar_effort,
            fit.fitted_effort,
        )


def _fits_dir():
    """Where fits are cached (``template_fit`` in the project's cache)."""
    from robots.cache import cache_folder

    return cache_folder("template_fit")


def _load_fit(path, model: TemplateModel) -> tuple[TemplateModel, EffortFit] | None:
    import json

    try:
        d = json.loads(path.read_text())
        fit = EffortFit(**{k: float(d[k]) for k in EffortFit.__dataclass_fields__})
        fitted = relieved(model, fit.relief, fit.longest_rest_m)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    from robots.cache import touch

    touch(path)
    return fitted, fit


def _store_fit(path, fit: EffortFit) -> None:
    import dataclasses

    from robots.files import atomic_write_json

    try:
        atomic_write_json(path, dataclasses.asdict(fit), parents=True)
    except OSError as exc:  # a read-only cache: the fit is only kept in this process
        log.debug("template fit not cached at %s (%s)", path, exc)


def _fit(model: TemplateModel, robot, target: float) -> tuple[TemplateModel, EffortFit]:
    l0 = model.legs[0].rest_length_m
    stroke = max(leg.max_length_m - leg.rest_length_m for leg in model.legs)
    first = stance_effort(robot, model)
    if first <= target:
        return model, EffortFit(first, first, 0.0, l0, 1.0, l0)
    if math.isinf(first):
        return model, EffortFit(first, first, 0.0, l0, 1.0, l0)
    longest = leg_reach_m(robot) - 1.25 * stroke
    best = (first, 0.0, model)
    for s in RELIEF_STEPS[1:]:
        candidate = relieved(model, s, longest)
        effort = stance_effort(robot, candidate)
        if effort < best[0]:
            best = (effort, s, candidate)
        if effort <= target:
            break
    effort, s, fitted = best
    return fitted, EffortFit(first, effort, s, fitted.legs[0].rest_length_m, 1.0 - 0.5 * s, longest)


def leg_force_capacity_n(robot, model: TemplateModel, lengths_m) -> np.ndarray:
    """The legs' force capacity: per template leg of ``model`` (rows) and leg length (columns,
    ``lengths_m``, m), the largest axial force (N, foot to hip) its robot feet together can push at
    the stance configuration of that length: the trunk level, each foot straight below its hip (the
    standing pose's lateral offset kept). The actuator commands ``u`` of a unit force along the leg
    solve ``B(q) u = J(q)^T f`` on the leg joints (joint motors: ``u = J^T f``), as in
    :func:`stance_effort`; a foot's capacity is the force at which its first actuator reaches its
    limit, a template leg's the sum over its feet. inf for a leg without robot feet."""
    import pinocchio as pin

    pm, data, q, robot_feet = _level_stand(robot, model)
    nrv = robot.state_map.n_root_v
    feet, hips = robot.foot_frame_ids, robot.hip_frame_ids
    lim = robot.limits
    hip_p = np.array([data.oMf[h].translation for h in hips])
    base = np.array([data.oMf[f].translation for f in feet])
    base[:, 0] = hip_p[:, 0]
    lengths = np.atleast_1d(np.asarray(lengths_m, dtype=float))
    out = np.full((len(model.legs), lengths.size), math.inf)
    # from the longest length down (the IK warm-started step by step keeps the knees bent one way)
    for c in np.argsort(-lengths):
        targets = base.copy()
        targets[:, 2] = hip_p[:, 2] - lengths[c]
        q = robot.feet_inverse_kinematics(q, targets)
        robot.update_kinematics(q, data)
        B = robot.actuation_matrix(q, data)
        per_foot = np.full(len(feet), math.inf)
        for i, fid in enumerate(feet):
            along = data.oMf[hips[i]].translation - data.oMf[fid].translation
            along[1] = 0.0  # in the sagittal plane, as the template's leg
            along /= np.linalg.norm(along)
            tau = pin.getFrameJacobian(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3].T @ along
            u = np.linalg.lstsq(B[nrv:], tau[nrv:], rcond=None)[0]
            worst = float(np.where(u >= 0.0, u / lim.force_max, u / lim.force_min).max())
            if worst > 0.0:
                per_foot[i] = 1.0 / worst
        for j, group in enumerate(robot_feet):
            if group:
                out[j, c] = float(per_foot[group].sum())
    return out
