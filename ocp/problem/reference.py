"""The reference one stride of the OCP tracks and starts from: :class:`TemplateReference`.

The OCP consumes only this dataclass. Two sources fill it:

* :func:`reference_from_orbit` -- the periodic orbit of the gait's template (:mod:`ocp.templates`),
  the template fitted to the robot by dynamic similarity
  (:func:`ocp.templates.robot.template_for_robot`, the fitting template mode uses too);
  :func:`reference_from_orbit_export` reads the same from an exported orbit (``orbit.json`` content
  and ``orbit.npz`` arrays of ``cursorial template --periodic``);
* :func:`impulse_reference` -- a point-mass-with-pitch stride built from the gait's contact schedule
  when no template orbit is available: half-sine vertical foot forces whose impulses carry the weight
  over the stride and cancel their pitch moments about the centre of mass, the body's height and pitch
  integrated from them (periodic, so the reference is itself a consistent rigid-body stride).

:func:`template_reference` tries the template orbit first and falls back to the impulse reference
when the gait has no template or its orbit cannot be found (an :class:`~ocp.OcpError`, nothing else);
``TemplateReference.source`` says which one was used and ``TemplateReference.description`` why, in
one line (the gait file's meta and ``cursorial gait`` carry it).

Conventions: x forward, z up, pitch about +y (nose down positive); ``body`` columns are the trunk's
``x, z, pitch, vx, vz, pitch_rate``; ``forces`` are world-frame ground reactions on the feet (N),
feet in robot order FL, FR, HL, HR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ocp import OcpError, gaits
from ocp.gaits import GaitSpec
from ocp.schedule import ContactSchedule
from robots.description import LEG_ORDER

REFERENCE_SOURCES = ("auto", "template", "impulse")


@dataclass(frozen=True)
class TemplateReference:
    """One periodic stride of the template (see the module docstring for units and frames)."""

    gait: str
    source: str
    period_s: float
    stride_length_m: float
    t: np.ndarray  # (M,) s, from 0 to period_s
    body: np.ndarray  # (M, 6): x, z, pitch, vx, vz, pitch_rate
    forces: np.ndarray  # (M, feet, 3) N, world frame
    touchdown_s: tuple[tuple[float, ...], ...]
    liftoff_s: tuple[tuple[float, ...], ...]
    notes: dict = field(default_factory=dict)
    #: one line: where the stride comes from and, for a fallback, why
    description: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise OcpError(f"reference period_s must be positive, got {self.period_s!r}")
        m = len(self.t)
        if self.body.shape != (m, 6) or self.forces.shape[0] != m or self.forces.shape[2] != 3:
            raise OcpError(
                f"reference arrays disagree: t {self.t.shape}, body {self.body.shape} (want ({m}, 6)), "
                f"forces {self.forces.shape} (want ({m}, feet, 3))"
            )

    @property
    def speed_m_s(self) -> float:
        return self.stride_length_m / self.period_s

    @property
    def n_feet(self) -> int:
        return self.forces.shape[1]

    def schedule(self) -> ContactSchedule:
        return ContactSchedule.from_events(
            self.gait, self.period_s, [list(x) for x in self.touchdown_s], [list(x) for x in self.liftoff_s]
        )

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body (len, 6) and forces (len, feet, 3) at ``times_s`` (periodic; x advances by a stride)."""
        times_s = np.asarray(times_s, dtype=float)
        wraps = np.floor(times_s / self.period_s)
        tau = times_s - wraps * self.period_s
        body = np.column_stack([np.interp(tau, self.t, self.body[:, j]) for j in range(6)])
        body[:, 0] += wraps * self.stride_length_m
        flat = self.forces.reshape(len(self.t), -1)
        forces = np.column_stack([np.interp(tau, self.t, flat[:, j]) for j in range(flat.shape[1])])
        return body, forces.reshape(len(times_s), self.n_feet, 3)


@dataclass(frozen=True)
class RobotBody:
    """What a planar reference needs of a robot: mass, pitch inertia, hips, heights, leg length."""

    mass_kg: float
    pitch_inertia_kg_m2: float
    hip_x_m: tuple[float, ...]  # hips relative to the centre of mass along the trunk x axis, per foot
    trunk_height_m: float  # standing trunk height
    leg_length_m: float
    gravity_m_s2: float


def robot_body(robot) -> RobotBody:
    """The :class:`RobotBody` of a loaded ``robots.Robot`` at its standing pose."""
    import pinocchio as pin

    model, data, q = robot.model, robot.model.createData(), robot.q_standing
    pin.ccrba(model, data, q, np.zeros(model.nv))
    pin.framesForwardKinematics(model, data, q)
    com = pin.centerOfMass(model, data, q)
    hips = [data.oMf[model.getFrameId(h, pin.FrameType.JOINT)].translation[0] - com[0] for h in robot.hip_frames]
    trunk = data.oMf[model.getFrameId(robot.trunk_frame, pin.FrameType.BODY)].translation
    return RobotBody(
        mass_kg=float(data.Ig.mass),
        pitch_inertia_kg_m2=float(data.Ig.inertia[1, 1]),
        hip_x_m=tuple(float(h) for h in hips),
        trunk_height_m=float(trunk[2]),
        leg_length_m=float(robot.leg_rest_length_m),
        gravity_m_s2=float(np.linalg.norm(model.gravity.linear)),
    )


def impulse_reference(
    gait: GaitSpec, body: RobotBody, speed_m_s: float, samples: int = 400, description: str = ""
) -> TemplateReference:
    """A periodic point-mass-with-pitch stride of ``gait`` at ``speed_m_s`` (module docstring): its
    schedule, and its period from its timing law (:meth:`~ocp.gaits.GaitSpec.period_s`). At 0 m/s it is
    the same stride in place (the timing law's stance time is its Froude cap there, the body's x stays 0)."""
    if not (math.isfinite(speed_m_s) and speed_m_s >= 0):
        raise OcpError(f"speed must be a number of m/s >= 0, got {speed_m_s!r}")
    sched = gait.schedule
    period = gait.period_s(speed_m_s, body.leg_length_m, body.gravity_m_s2)
    t = np.linspace(0.0, period, samples + 1)
    phase = t / period
    hip = np.asarray(body.hip_x_m)
    front = hip > 0.0
    if not front.any() or front.all():
        raise OcpError(f"impulse reference needs hips ahead of and behind the centre of mass, got hip x {hip}")
    # impulses: front share I_F, hind I_H with I_F + I_H = m g T and I_F x_F + I_H x_H = 0
    x_f, x_h = hip[front].mean(), hip[~front].mean()
    weight_impulse = body.mass_kg * body.gravity_m_s2 * period
    i_front = weight_impulse * (-x_h) / (x_f - x_h)
    i_hind = weight_impulse - i_front
    share = np.where(front, i_front / front.sum(), i_hind / (~front).sum())
    forces = np.zeros((len(t), sched.n_feet, 3))
    for i in range(sched.n_feet):
        rel = (phase - sched.touchdown[i]) % 1.0
        stance_s = sched.duty[i] * period
        on = rel < sched.duty[i]
        # half sine with impulse share[i]: amplitude * 2 stance / pi
        amplitude = share[i] * math.pi / (2.0 * stance_s)
        forces[:, i, 2] = np.where(on, amplitude * np.sin(np.pi * rel / sched.duty[i]), 0.0)
    # body: z and pitch from the forces (periodic, zero-mean rates), x at constant speed
    fz = forces[:, :, 2].sum(axis=1)
    moment = -(forces[:, :, 2] * hip).sum(axis=1)  # M_y = rz fx - rx fz, fx = 0
    z_acc = fz / body.mass_kg - body.gravity_m_s2
    th_acc = moment / body.pitch_inertia_kg_m2
    z, vz = _periodic_double_integral(t, z_acc)
    th, w = _periodic_double_integral(t, th_acc)
    body_arr = np.column_stack([speed_m_s * t, z + body.trunk_height_m, th, np.full_like(t, speed_m_s), vz, w])
    td, lo = [], []
    for i in range(sched.n_feet):
        td.append((sched.touchdown[i] * period,))
        lo.append((((sched.touchdown[i] + sched.duty[i]) % 1.0) * period,))
    return TemplateReference(
        gait=gait.name,
        source="impulse",
        period_s=period,
        stride_length_m=speed_m_s * period,
        t=t,
        body=body_arr,
        forces=forces,
        touchdown_s=tuple(td),
        liftoff_s=tuple(lo),
        notes={"stance_time_s": gait.timing.stance_time_s(speed_m_s, body.leg_length_m, body.gravity_m_s2)},
        description=(description or "impulse reference (point mass with pitch, half-sine forces on the schedule)")
        + (", in place (0 m/s: the timing law's longest stance, x held at 0)" if speed_m_s == 0.0 else ""),
    )


def _periodic_double_integral(t: np.ndarray, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (zero mean) and rate (chosen so the position is periodic) from a periodic acceleration."""
    dt = np.diff(t)
    rate = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * dt)])
    pos = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    # add a constant rate c: pos + c t must return to pos[0] at T
    c = -(pos[-1] - pos[0]) / (t[-1] - t[0])
    rate = rate + c
    pos = pos + c * (t - t[0])
    return pos - pos.mean(), rate


def _reference(gait, t, body, forces, touchdown_s, liftoff_s, period, stride, notes, description):
    """A template-source :class:`TemplateReference` from one stride's samples; drops repeated
    event instants (the orbit's stride repeats them) so that ``t`` increases strictly."""
    keep = np.concatenate([[True], np.diff(t) > 1e-12])
    return TemplateReference(
        gait=gait,
        source="template",
        period_s=period,
        stride_length_m=stride,
        t=t[keep],
        body=body[keep],
        forces=forces[keep],
        touchdown_s=touchdown_s,
        liftoff_s=liftoff_s,
        notes=notes,
        description=description,
    )


def reference_from_orbit(
    orbit, gait: str, feet: tuple[str, ...] = LEG_ORDER, description: str = ""
) -> TemplateReference:
    """The stride of a periodic template orbit (:class:`ocp.templates.periodic.Orbit`) as the
    reference of ``gait`` (forces keyed by the template's robot legs, in ``feet`` order)."""
    from ocp.templates import periodic

    st = periodic.stride(orbit)
    missing = [leg for leg in feet if leg not in st.forces]
    if missing:
        raise OcpError(f"the {orbit.model.name} template drives no robot leg {', '.join(missing)}")
    forces = np.zeros((len(st.t), len(feet), 3))
    for i, leg in enumerate(feet):
        forces[:, i, 0] = st.forces[leg][:, 0]
        forces[:, i, 2] = st.forces[leg][:, 1]
    td = tuple(tuple(float(x) for x in st.touchdown_s[leg]) for leg in feet)
    lo = tuple(tuple(float(x) for x in st.liftoff_s[leg]) for leg in feet)
    mult = orbit.floquet_multipliers
    notes = {"floquet_abs": [float(abs(m)) for m in mult], "stable": bool(np.max(np.abs(mult)) < 1.0)}
    return _reference(
        gait, st.t, st.body, forces, td, lo, float(orbit.period_s), float(orbit.stride_length_m), notes, description
    )


def reference_from_orbit_export(info: dict, arrays: dict, feet: tuple[str, ...] = LEG_ORDER) -> TemplateReference:
    """Adapter from an exported orbit (``ocp.templates.periodic.export``: ``orbit.json`` dict,
    ``orbit.npz`` arrays), e.g. one written by ``cursorial template --periodic``."""
    try:
        t = np.asarray(arrays["t"], dtype=float)
        body = np.asarray(arrays["body"], dtype=float)
        forces = np.zeros((len(t), len(feet), 3))
        for i, leg in enumerate(feet):
            f = np.asarray(arrays[f"force_{leg}"], dtype=float)
            forces[:, i, 0] = f[:, 0]
            forces[:, i, 2] = f[:, 1]
        legs = info["legs"]
        td = tuple(tuple(float(x) for x in legs[leg]["touchdown_s"]) for leg in feet)
        lo = tuple(tuple(float(x) for x in legs[leg]["liftoff_s"]) for leg in feet)
        period, stride = float(info["period_s"]), float(info["stride_length_m"])
        gait = str(info["template"])
    except KeyError as exc:
        raise OcpError(f"template orbit export lacks {exc.args[0]!r}") from None
    notes = {"floquet_abs": info.get("floquet_abs"), "stable": info.get("stable")}
    return _reference(gait, t, body, forces, td, lo, period, stride, notes, f"{gait} template orbit (exported)")


def _template_orbit_reference(gait: GaitSpec, robot, speed_m_s: float) -> TemplateReference:
    """The orbit of ``gait``'s template fitted to ``robot`` (dynamic similarity) at ``speed_m_s``."""
    from ocp.templates import periodic
    from ocp.templates.robot import template_for_robot

    model = template_for_robot(gait.name, robot, "tuned")
    made_for = gait.template_model("tuned")
    mu = model.body.mass_kg / made_for.body.mass_kg
    lam = model.legs[0].rest_length_m / made_for.legs[0].rest_length_m
    orbit = periodic.periodic_orbit(model, speed_m_s)
    description = (
        f"{gait.name} template orbit, the template fitted to {robot.name} by dynamic similarity "
        f"(mass x{mu:.3g}, length x{lam:.3g})"
    )
    ref = reference_from_orbit(orbit, gait.name, description=description)
    ref.schedule()  # one stance per foot per stride, or OcpError
    return ref


def template_reference(robot, gait: str, speed_m_s: float, source: str = "auto") -> TemplateReference:
    """The reference stride of ``gait`` at ``speed_m_s`` for ``robot``.

    ``source``: ``"template"`` (the periodic orbit of the gait's template fitted to the robot, error
    if the gait has none or it fails), ``"impulse"`` (:func:`impulse_reference`), ``"auto"`` (the
    orbit, else the impulse reference; ``description`` says why)."""
    if source not in REFERENCE_SOURCES:
        from robots.errors import choices_message

        raise OcpError(choices_message("reference source", source, REFERENCE_SOURCES))
    spec = gaits.get(gait)
    body = robot_body(robot)
    if source == "impulse":
        return impulse_reference(spec, body, speed_m_s, description="impulse reference (asked for)")
    if spec.template is None:
        if source == "template":
            raise OcpError(
                f"no template for {gait} (templates: {', '.join(gaits.with_template())}); use reference impulse or auto"
            )
        return impulse_reference(spec, body, speed_m_s, description=f"impulse reference: no template for {gait}")
    try:
        return _template_orbit_reference(spec, robot, speed_m_s)
    except OcpError as exc:
        if source == "template":
            raise OcpError(f"template orbit of {gait} at {speed_m_s} m/s not available: {exc}") from None
        ref = impulse_reference(
            spec, body, speed_m_s, description=f"impulse reference: the {gait} template has no orbit here ({exc})"
        )
        ref.notes["template_orbit_error"] = str(exc)
        return ref
