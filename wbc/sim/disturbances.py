"""Disturbances of the simulated plant: pushes, payloads, terrain, degraded sensing and actuation.

One typed dataclass per family, in SI units and the world frame, each with its command-line form
(``cursorial sim ... --disturb push:t=10,impulse=400``; :func:`parse` reads it, ``spec()`` writes
it back). A disturbance acts on the plant only: the controller keeps its own model, and what it
measures changes only through the sensor families. Four kinds, each applied by the harness
(:class:`wbc.sim.Simulation`):

* **terrain** (``step``, ``slope``, ``rough``): edits the MuJoCo scene before it is compiled, and
  gives the ground height ``height(x, y)`` (the harness measures the trunk's height above it for
  falls, and logs the height under every touch-down);
* **plant changes** at an onset time ``t`` (``mass``, ``com``, ``friction``, ``lag``,
  ``force-gain``, ``supply``): edit the plant's own copy of the MuJoCo model, or its actuator
  envelope;
* **sensing** from an onset time (``latency``, ``imu``, ``encoder``, ``contact-delay``): the
  :class:`wbc.sim.plant.SensorChannel` between the plant and the controller;
* **pushes**: a world-frame force on the trunk's centre of mass, spread evenly over the push.

After the run each disturbance reports what the plant actually felt (``report``): a push's
momentum change over its window next to the commanded impulse, the terrain height under each
touch-down, the delivered force gain, the noise actually added, and so on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from ocp.templates.conventions import GRAVITY_M_S2
from wbc import WbcError

#: the harness's control period (s); latencies and delays are whole numbers of it
CONTROL_DT_S = 0.001
#: half-width (m) of the boxes that make steps and slopes across the track
TRACK_HALF_WIDTH_M = 50.0
#: depth (m) of terrain boxes below their surface
TERRAIN_DEPTH_M = 1.0


class DisturbanceError(WbcError):
    """A disturbance SPEC that cannot be read, or that does not fit the robot."""


_REQUIRED = object()


@dataclass(frozen=True)
class _Param:
    """One value of a SPEC: ``key`` None for positional values; ``count`` (min, max) numbers."""

    attr: str
    key: str | None
    count: tuple[int, int] = (1, 1)
    default: object = _REQUIRED
    integer: bool = False
    #: the name the form gives the value (positional values: F, MS, ...)
    label: str | None = None


class Disturbance:
    """Base of every family. Subclasses are frozen dataclasses with ``FAMILY``, ``FORM`` (the
    command-line form shown in errors) and ``PARAMS`` (how the form maps onto their fields)."""

    FAMILY: ClassVar[str] = ""
    FORM: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[_Param, ...]] = ()
    #: "terrain", "plant", "sensor" or "push"
    KIND: ClassVar[str] = ""
    #: how many control ticks of measurement history the disturbance needs (latencies, delays)
    delay_ticks: ClassVar[int] = 0

    def validate(self) -> None:
        """Raise ``ValueError`` with a short reason for values outside the family's range."""

    def check_robot(self, robot) -> None:
        """Raise :class:`DisturbanceError` if the family does not apply to ``robot``."""

    def apply(self, sim) -> None:
        """Change the plant or its sensing (timed families, at their onset)."""

    def felt(self, sim, arrays: dict) -> dict:
        """What the plant felt, measured on the run (``arrays``: the log's arrays)."""
        return {}

    def report(self, sim, arrays: dict) -> dict:
        out = self.describe()
        if hasattr(self, "onset_s"):
            out["applied_at_s"] = sim.onset_times.get(self.spec())
        out["felt"] = self.felt(sim, arrays)
        return out

    def spec(self) -> str:
        """The SPEC string that :func:`parse` reads back into an equal disturbance."""
        positional, keyed = [], []
        for p in self.PARAMS:
            value = getattr(self, p.attr)
            if value is None or (p.default is not _REQUIRED and value == p.default and p.key is not None):
                continue
            values = value if isinstance(value, tuple) else (value,)
            text = ",".join(_fmt(x) for x in values)
            (positional if p.key is None else keyed).append(text if p.key is None else f"{p.key}={text}")
        return f"{self.FAMILY}:" + ",".join(positional + keyed)

    def describe(self) -> dict:
        """Typed values with their units, for ``summary.json``."""
        return {
            "family": self.FAMILY,
            "spec": self.spec(),
            **{f.name: _jsonable(getattr(self, f.name)) for f in fields(self)},
        }


def _fmt(x: float) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _jsonable(value):
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


# ----------------------------------------------------------------------------------------------
# pushes
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Push(Disturbance):
    """An impulse (N s, world frame) on the trunk, spread evenly over ``duration_s`` from ``t_s``;
    with ``phase`` from the first stride phase ``phase`` in [0, 1) after ``t_s`` (phase 0 = touch-down
    of the first foot, FL, as in ``cursorial compare``; the stride period is the last measured
    between two FL touch-downs)."""

    t_s: float
    impulse_n_s: tuple[float, float, float]
    duration_s: float = 0.1
    phase: float | None = None

    FAMILY: ClassVar[str] = "push"
    FORM: ClassVar[str] = "push:t=T,impulse=IX[,IY[,IZ]][,duration=D][,phase=P]"
    KIND: ClassVar[str] = "push"
    PARAMS: ClassVar[tuple[_Param, ...]] = (
        _Param("t_s", "t"),
        _Param("impulse_n_s", "impulse", (1, 3)),
        _Param("duration_s", "duration", default=0.1),
        _Param("phase", "phase", default=None),
    )

    def __post_init__(self) -> None:
        imp = tuple(float(x) for x in np.atleast_1d(self.impulse_n_s))
        object.__setattr__(self, "impulse_n_s", imp + (0.0,) * (3 - len(imp)))

    def validate(self) -> None:
        if self.t_s < 0.0:
            raise ValueError(f"T must be >= 0 s, got {self.t_s:g}")
        if self.duration_s < CONTROL_DT_S:
            raise ValueError(
                f"duration D must be at least one control tick ({CONTROL_DT_S:g} s), got {self.duration_s:g}"
            )
        if self.phase is not None and not 0.0 <= self.phase < 1.0:
            raise ValueError(f"phase P must lie in [0, 1), got {self.phase:g}")

    def check_robot(self, robot) -> None:
        if not robot.root_kind.lateral_axes and self.impulse_n_s[1] != 0.0:
            raise DisturbanceError(
                f"disturbance {self.spec()!r}: a planar root runs on rails and cannot be pushed sideways "
                "(IY must be 0); use --root free"
            )

    def spec(self) -> str:
        imp = list(self.impulse_n_s)
        while len(imp) > 1 and imp[-1] == 0.0:
            imp.pop()
        parts = [f"t={_fmt(self.t_s)}", "impulse=" + ",".join(_fmt(x) for x in imp)]
        if self.duration_s != 0.1:
            parts.append(f"duration={_fmt(self.duration_s)}")
        if self.phase is not None:
            parts.append(f"phase={_fmt(self.phase)}")
        return "push:" + ",".join(parts)

    def describe(self) -> dict:
        out = super().describe()
        out["spec"] = self.spec()
        return out

    def felt(self, sim, arrays: dict) -> dict:
        driver = next(p for p in sim._pushes if p.push is self)
        return driver.report()


# ----------------------------------------------------------------------------------------------
# plant changes at an onset time
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Timed(Disturbance):
    """A change of the plant or of its sensing from ``onset_s`` on (``t=T``, default 0)."""

    onset_s: float = 0.0

    def validate(self) -> None:
        if self.onset_s < 0.0:
            raise ValueError(f"onset t must be >= 0 s, got {self.onset_s:g}")
        self.validate_values()

    def validate_values(self) -> None:
        pass


_ONSET = _Param("onset_s", "t", default=0.0)


def _after(sim, arrays: dict, dist) -> np.ndarray:
    """Mask of the logged ticks from the disturbance's onset on."""
    t = arrays.get("t", np.zeros(0))
    t_on = sim.onset_times.get(dist.spec())
    return np.zeros(t.shape, bool) if t_on is None else t >= t_on - 1e-9


def _noise_std(sim, arrays: dict, dist, rows) -> float | None:
    """Standard deviation of what the channel added (measured minus true, before any delay is
    undone) over the given coordinates, from the onset on (None without measured arrays)."""
    if "q_measured" not in arrays:
        return None
    mask = _after(sim, arrays, dist)
    if not mask.any():
        return None
    return float(
        np.std(rows(arrays["q_measured"][mask], arrays["v_measured"][mask], arrays["q"][mask], arrays["v"][mask]))
    )


@dataclass(frozen=True)
class Mass(_Timed):
    """Trunk mass and rotational inertia times ``1 + fraction`` (a payload fixed at the trunk's CoM)."""

    fraction: float = 0.0

    FAMILY: ClassVar[str] = "mass"
    FORM: ClassVar[str] = "mass:F[,t=T]  (trunk mass and inertia x (1+F), F > -1)"
    KIND: ClassVar[str] = "plant"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("fraction", None, label="F"), _ONSET)

    def validate_values(self) -> None:
        if self.fraction <= -1.0:
            raise ValueError(f"F must be > -1 (the mass stays positive), got {self.fraction:g}")

    def apply(self, sim) -> None:
        b = sim.trunk_body
        sim.state_of(self)["before"] = (float(sim.m.body_mass[b]), sim.m.body_inertia[b].tolist())
        sim.m.body_mass[b] *= 1.0 + self.fraction
        sim.m.body_inertia[b] *= 1.0 + self.fraction
        sim.refresh_constants()
        sim.plant_mass_kg = sim.total_mass_kg()

    def felt(self, sim, arrays: dict) -> dict:
        b = sim.trunk_body
        before = sim.state_of(self).get("before")
        return {
            "trunk_mass_kg": [before[0] if before else None, float(sim.m.body_mass[b])],
            "trunk_inertia_kg_m2": [before[1] if before else None, sim.m.body_inertia[b].tolist()],
            "plant_total_mass_kg": sim.total_mass_kg(),
            "controller_model_mass_kg": float(sim.robot.mass_kg),
        }


@dataclass(frozen=True)
class Com(_Timed):
    """A payload that moves the trunk's centre of mass by (dx, dy) in the trunk frame (m); the
    trunk's inertia about its centre of mass is kept."""

    offset_m: tuple[float, float] = (0.0, 0.0)

    FAMILY: ClassVar[str] = "com"
    FORM: ClassVar[str] = "com:DX[,DY][,t=T]  (trunk CoM shift, m, trunk frame)"
    KIND: ClassVar[str] = "plant"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("offset_m", None, (1, 2), label="DX,DY"), _ONSET)

    def __post_init__(self) -> None:
        off = tuple(float(x) for x in np.atleast_1d(self.offset_m))
        object.__setattr__(self, "offset_m", off + (0.0,) * (2 - len(off)))

    def check_robot(self, robot) -> None:
        if not robot.root_kind.lateral_axes and self.offset_m[1] != 0.0:
            raise DisturbanceError(
                f"disturbance {self.spec()!r}: on a planar root the rails carry a sideways CoM shift "
                "(DY must be 0); use --root free"
            )

    def spec(self) -> str:
        off = list(self.offset_m)
        if off[1] == 0.0:
            off.pop()
        out = "com:" + ",".join(_fmt(x) for x in off)
        return out + (f",t={_fmt(self.onset_s)}" if self.onset_s else "")

    def apply(self, sim) -> None:
        b = sim.trunk_body
        sim.state_of(self)["before"] = sim.m.body_ipos[b].tolist()
        sim.m.body_ipos[b, :2] += np.asarray(self.offset_m)
        sim.refresh_constants()

    def felt(self, sim, arrays: dict) -> dict:
        import pinocchio as pin

        b = sim.trunk_body
        model = sim.robot.model
        fid = model.getFrameId(sim.robot.trunk_frame, pin.FrameType.BODY)
        controller_com = model.inertias[model.frames[fid].parentJoint].lever.tolist()
        return {
            "trunk_com_in_trunk_frame_m": [sim.state_of(self).get("before"), sim.m.body_ipos[b].tolist()],
            "controller_model_trunk_com_m": controller_com,
        }


@dataclass(frozen=True)
class Friction(_Timed):
    """Ground-foot friction coefficient (every ground geom and every foot)."""

    mu: float = 0.8

    FAMILY: ClassVar[str] = "friction"
    FORM: ClassVar[str] = "friction:MU[,t=T]  (MU > 0)"
    KIND: ClassVar[str] = "plant"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("mu", None, label="MU"), _ONSET)

    def validate_values(self) -> None:
        if not self.mu > 0.0:
            raise ValueError(f"MU must be > 0, got {self.mu:g}")

    def apply(self, sim) -> None:
        ids = np.concatenate([sim.ground_geoms, sim.foot_geoms])
        sim.state_of(self)["before"] = float(sim.m.geom_friction[sim.ground_geoms[0], 0])
        sim.m.geom_friction[ids, 0] = self.mu

    def felt(self, sim, arrays: dict) -> dict:
        out = {"mu": [sim.state_of(self).get("before"), self.mu]}
        F = arrays.get("foot_forces")
        if F is not None and F.size:
            mask = _after(sim, arrays, self)[:, None] & arrays["contact"]
            fz = F[..., 2][mask]
            ft = np.hypot(F[..., 0], F[..., 1])[mask]
            loaded = fz > 0.05 * sim.robot.mass_kg * GRAVITY_M_S2
            out["max_tangential_over_normal"] = float((ft[loaded] / fz[loaded]).max()) if loaded.any() else None
            out["stance_ticks_at_the_cone"] = int((ft[loaded] >= 0.98 * self.mu * fz[loaded]).sum())
        return out


@dataclass(frozen=True)
class Lag(_Timed):
    """Hydraulic force lag: the cylinders' first-order time constant times ``scale``."""

    scale: float = 1.0

    FAMILY: ClassVar[str] = "lag"
    FORM: ClassVar[str] = "lag:SCALE[,t=T]  (hydraulic force lag x SCALE, SCALE > 0)"
    KIND: ClassVar[str] = "plant"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("scale", None, label="SCALE"), _ONSET)

    def validate_values(self) -> None:
        if not self.scale > 0.0:
            raise ValueError(f"SCALE must be > 0, got {self.scale:g}")

    def check_robot(self, robot) -> None:
        if not robot.actuation.force_lag_s > 0.0:
            raise DisturbanceError(
                f"disturbance {self.spec()!r}: {robot.name} has no actuator force lag to scale "
                f"({robot.actuation.kind}); lag applies to hydraulic cylinders"
            )

    def apply(self, sim) -> None:
        import mujoco

        filt = np.isin(sim.m.actuator_dyntype, (mujoco.mjtDyn.mjDYN_FILTER, mujoco.mjtDyn.mjDYN_FILTEREXACT))
        sim.state_of(self)["before"] = sim.m.actuator_dynprm[filt, 0].tolist()
        sim.m.actuator_dynprm[filt, 0] *= self.scale
        sim.state_of(self)["after"] = sim.m.actuator_dynprm[filt, 0].tolist()

    def felt(self, sim, arrays: dict) -> dict:
        return {"time_constant_s": [sim.state_of(self).get("before"), sim.state_of(self).get("after")]}


@dataclass(frozen=True)
class ForceGain(_Timed):
    """Every actuator delivers ``1 + fraction`` times the force it is commanded (cylinders: the force
    after their lag; joint motors: the torque)."""

    fraction: float = 0.0

    FAMILY: ClassVar[str] = "force-gain"
    FORM: ClassVar[str] = "force-gain:F[,t=T]  (delivered force x (1+F), F > -1)"
    KIND: ClassVar[str] = "plant"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("fraction", None, label="F"), _ONSET)

    def validate_values(self) -> None:
        if self.fraction <= -1.0:
            raise ValueError(f"F must be > -1, got {self.fraction:g}")

    def apply(self, sim) -> None:
        sim.m.actuator_gainprm[:, 0] *= 1.0 + self.fraction

    def felt(self, sim, arrays: dict) -> dict:
        """The delivered force against the actuators' own state (the lagged command): the least-squares
        gain over the ticks from the onset on."""
        out = {"gain": 1.0 + self.fraction}
        if "actuator_activation" in arrays:
            mask = _after(sim, arrays, self)
            a, u = arrays["actuator_activation"][mask], arrays["actuator_force_now"][mask]
            out["delivered_over_commanded"] = float((a * u).sum() / (a * a).sum()) if (a * a).sum() > 0 else None
        return out


@dataclass(frozen=True)
class Supply(_Timed):
    """Supply pressure times ``factor``: the cylinders' stall forces scale with it and their no-load
    rod speed with its square root (orifice flow), so the force-velocity envelope shrinks."""

    factor: float = 1.0

    FAMILY: ClassVar[str] = "supply"
    FORM: ClassVar[str] = "supply:F[,t=T]  (supply pressure x F, F > 0)"
    KIND: ClassVar[str] = "plant"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("factor", None, label="F"), _ONSET)

    def validate_values(self) -> None:
        if not self.factor > 0.0:
            raise ValueError(f"F must be > 0, got {self.factor:g}")

    def check_robot(self, robot) -> None:
        if not robot.actuation.supports_supply_pressure:
            raise DisturbanceError(
                f"disturbance {self.spec()!r}: {robot.name} has {robot.actuation.kind} actuators; "
                "supply applies to hydraulic cylinders"
            )

    def apply(self, sim) -> None:
        sim.plant.supply_factor = self.factor

    def felt(self, sim, arrays: dict) -> dict:
        lim = sim.robot.limits
        f = self.factor
        return {
            "push_force_n": [float(lim.force_max[0]), float(f * lim.force_max[0])],
            "pull_force_n": [float(-lim.force_min[0]), float(-f * lim.force_min[0])],
            "rod_speed_max_m_s": [float(lim.rod_speed_max_m_s[0]), float(math.sqrt(f) * lim.rod_speed_max_m_s[0])],
            "ticks_clipped_by_the_lower_supply": int(sim.plant.supply_clipped_ticks),
        }


# ----------------------------------------------------------------------------------------------
# sensing
# ----------------------------------------------------------------------------------------------


def _whole_ticks(ms: float, what: str) -> int:
    ticks = ms * 1e-3 / CONTROL_DT_S
    if ms < 0.0 or abs(ticks - round(ticks)) > 1e-9:
        raise ValueError(f"{what} must be a whole number >= 0 of {CONTROL_DT_S * 1e3:g} ms control ticks, got {ms:g}")
    return int(round(ticks))


@dataclass(frozen=True)
class _Delay(_Timed):
    """A delay of whole control ticks in the sensor channel (``CHANNEL_FIELD`` of its model)."""

    ms: float = 0.0

    KIND: ClassVar[str] = "sensor"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("ms", None, label="MS"), _ONSET)
    CHANNEL_FIELD: ClassVar[str] = ""

    def validate_values(self) -> None:
        _whole_ticks(self.ms, "MS")

    @property
    def ticks(self) -> int:
        return _whole_ticks(self.ms, "MS")

    @property
    def delay_ticks(self) -> int:
        return self.ticks

    def apply(self, sim) -> None:
        sim.plant.channel.update(**{self.CHANNEL_FIELD: self.ticks})

    def _measured_delay(self, sim, arrays: dict, measured: str, true: str, max_shift: int) -> dict:
        """The shift (ticks) that maps the true ``true`` channel onto what the controller got, from
        the onset on, and the largest mismatch left at that shift."""
        mask = _after(sim, arrays, self)
        if measured not in arrays or mask.sum() <= max_shift:
            return {}
        best, mismatch = _best_shift(arrays[measured], arrays[true], int(np.argmax(mask)), max_shift)
        return {
            "measured_delay_ticks": best,
            "measured_delay_ms": best * CONTROL_DT_S * 1e3,
            "max_abs_mismatch": mismatch,
        }


@dataclass(frozen=True)
class Latency(_Delay):
    """Every measurement (state and contacts) reaches the controller ``ms`` milliseconds late."""

    FAMILY: ClassVar[str] = "latency"
    FORM: ClassVar[str] = "latency:MS[,t=T]  (whole ms)"
    CHANNEL_FIELD: ClassVar[str] = "latency_ticks"

    def felt(self, sim, arrays: dict) -> dict:
        return self._measured_delay(sim, arrays, "q_measured", "q", self.ticks + 2)


@dataclass(frozen=True)
class ContactDelay(_Delay):
    """The contact flags reach the controller ``ms`` milliseconds late (on top of any latency)."""

    FAMILY: ClassVar[str] = "contact-delay"
    FORM: ClassVar[str] = "contact-delay:MS[,t=T]  (whole ms)"
    CHANNEL_FIELD: ClassVar[str] = "contact_delay_ticks"

    def felt(self, sim, arrays: dict) -> dict:
        """The contact flags' delay, the latency included."""
        latency = sim.plant.channel.model.latency_ticks
        return self._measured_delay(sim, arrays, "contact_measured", "contact", self.ticks + latency + 3)


def _best_shift(measured: np.ndarray, true: np.ndarray, i0: int, max_shift: int) -> tuple[int, float]:
    """The delay (ticks) that best maps ``true`` onto ``measured`` from tick ``i0`` on, and the
    largest mismatch left at that delay."""
    errors = []
    for shift in range(max_shift + 1):
        idx = np.arange(max(i0, shift), len(true))
        diff = np.abs(measured[idx].astype(float) - true[idx - shift].astype(float))
        errors.append(float(diff.max()) if diff.size else math.inf)
    best = int(np.argmin(errors))
    return best, errors[best]


@dataclass(frozen=True)
class Imu(_Timed):
    """White noise on the measured trunk orientation (rad, per axis) and angular velocity (rad/s)."""

    angle_rad: float = 0.0
    gyro_rad_s: float = 0.0

    FAMILY: ClassVar[str] = "imu"
    FORM: ClassVar[str] = "imu:ANG,GYRO[,t=T]  (noise std, rad and rad/s)"
    KIND: ClassVar[str] = "sensor"
    PARAMS: ClassVar[tuple[_Param, ...]] = (
        _Param("angle_rad", None, label="ANG"),
        _Param("gyro_rad_s", None, label="GYRO"),
        _ONSET,
    )

    def validate_values(self) -> None:
        if self.angle_rad < 0.0 or self.gyro_rad_s < 0.0:
            raise ValueError(f"ANG and GYRO are standard deviations >= 0, got {self.angle_rad:g}, {self.gyro_rad_s:g}")

    def apply(self, sim) -> None:
        sim.plant.channel.update(orientation_noise_rad=self.angle_rad, gyro_noise_rad_s=self.gyro_rad_s)

    def felt(self, sim, arrays: dict) -> dict:
        root = sim.robot.root_kind

        def angle(qm, vm, q, v):  # rotation from the true to the measured orientation
            return root.rotation_between(q, qm)

        def gyro(qm, vm, q, v):
            w = root.angular_velocity
            return vm[:, w] - v[:, w]

        return {
            "orientation_noise_std_rad": _noise_std(sim, arrays, self, angle),
            "gyro_noise_std_rad_s": _noise_std(sim, arrays, self, gyro),
        }


@dataclass(frozen=True)
class Encoder(_Timed):
    """White noise on the measured joint angles (rad, std)."""

    rad: float = 0.0

    FAMILY: ClassVar[str] = "encoder"
    FORM: ClassVar[str] = "encoder:RAD[,t=T]  (joint angle noise std, rad)"
    KIND: ClassVar[str] = "sensor"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("rad", None, label="RAD"), _ONSET)

    def validate_values(self) -> None:
        if self.rad < 0.0:
            raise ValueError(f"RAD is a standard deviation >= 0, got {self.rad:g}")

    def apply(self, sim) -> None:
        sim.plant.channel.update(position_noise=self.rad)

    def felt(self, sim, arrays: dict) -> dict:
        nr = sim.robot.state_map.n_root_q
        return {"joint_noise_std_rad": _noise_std(sim, arrays, self, lambda qm, vm, q, v: qm[:, nr:] - q[:, nr:])}


# ----------------------------------------------------------------------------------------------
# terrain
# ----------------------------------------------------------------------------------------------


class Terrain:
    """Ground height ``height(x, y)`` (m, world) and the scene edit that builds it; flat by default."""

    name = "flat"

    def height(self, x, y):
        return np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape) if np.ndim(x) or np.ndim(y) else 0.0

    def edit(self, spec, x_max_m: float, y_half_m: float) -> None:
        """Add the terrain to a scene ``spec`` whose ground is one plane at z = 0, for a run that
        stays within x < ``x_max_m`` and |y| < ``y_half_m``."""

    def felt(self, sim, arrays: dict) -> dict:
        """Every touch-down: time, foot, where, the terrain's height there and the foot sphere's
        lowest point (``foot_bottom_z_m``; a few mm below the height is the contact's penetration)."""
        return touchdown_heights(sim, arrays, self)


#: a foot's contact counts as a touch-down after at least this long in the air (s): shorter gaps
#: are the contact's chatter at impact (a few ms), not a stride
TOUCHDOWN_MIN_AIR_S = 0.03


def touchdown_ticks(
    contact: np.ndarray, dt_s: float = CONTROL_DT_S, min_air_s: float = TOUCHDOWN_MIN_AIR_S
) -> np.ndarray:
    """Indices of touch-downs in one foot's contact flags: rising edges after ``min_air_s`` in the air
    (the first contact of a run counts when the foot started in the air)."""
    c = np.asarray(contact, bool)
    rises = np.flatnonzero(c[1:] & ~c[:-1]) + 1
    falls = np.flatnonzero(~c[1:] & c[:-1]) + 1
    out = []
    for k in rises:
        before = falls[falls < k]
        air_from = before[-1] if before.size else 0
        if before.size == 0 and c[0]:
            continue
        if (k - air_from) * dt_s >= min_air_s - 1e-12:
            out.append(k)
    return np.asarray(out, dtype=int)


def touchdown_heights(sim, arrays: dict, terrain) -> dict:
    C = arrays.get("contact")
    if C is None or not len(C):
        return {"touchdowns": []}
    robot = sim.robot
    rows = []
    for foot in range(C.shape[1]):
        for k in touchdown_ticks(C[:, foot], sim.config.control_dt_s):
            rows.append((int(k), foot))
    rows.sort()
    out = []
    for k, foot in rows:
        p = robot.foot_positions(arrays["q"][k])[foot]
        out.append(
            {
                "t_s": float(arrays["t"][k]),
                "foot": robot.feet[foot],
                "x_m": float(p[0]),
                "y_m": float(p[1]),
                "terrain_z_m": float(terrain.height(float(p[0]), float(p[1]))),
                "foot_bottom_z_m": float(p[2] - robot.foot_radius_m),
            }
        )
    gaps = [r["foot_bottom_z_m"] - r["terrain_z_m"] for r in out]
    return {
        "touchdowns": out,
        "count": len(out),
        "max_abs_foot_minus_terrain_m": float(np.abs(gaps).max()) if gaps else None,
        "terrain_z_range_m": [min(r["terrain_z_m"] for r in out), max(r["terrain_z_m"] for r in out)] if out else None,
    }


FLAT = Terrain()


def _ground_plane(spec):
    import mujoco

    planes = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE]
    if len(planes) != 1:
        raise DisturbanceError(f"terrain needs a scene with one ground plane, this one has {len(planes)}")
    return planes[0]


def _add_ground_box(spec, plane, name: str, center, half, angle_rad: float = 0.0) -> None:
    """A static box with the ground plane's contact properties, rotated by ``angle_rad`` about +y
    with its x axis pointing up the slope (``angle_rad`` > 0: rising with x)."""
    import mujoco

    a = -angle_rad  # a rotation about +y by a takes x to (cos a, 0, -sin a)
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=list(center),
        size=list(half),
        quat=[math.cos(0.5 * a), 0.0, math.sin(0.5 * a), 0.0],
        friction=list(plane.friction),
        solref=list(plane.solref),
        solimp=list(plane.solimp),
        condim=plane.condim,
        material=plane.material,
        rgba=[0.35, 0.45, 0.5, 1.0],
    )


def _flat_box(spec, plane, name: str, x0: float, x1: float, top: float, bottom: float) -> None:
    _add_ground_box(
        spec,
        plane,
        name,
        (0.5 * (x0 + x1), 0.0, 0.5 * (top + bottom)),
        (0.5 * (x1 - x0), TRACK_HALF_WIDTH_M, 0.5 * (top - bottom)),
    )


_FAR_BACK_M = 100.0


@dataclass(frozen=True)
class Step(Terrain, Disturbance):
    """A step across the track at x = ``x_m``: the ground is ``height_m`` higher beyond it (lower
    for a negative height)."""

    x_m: float
    height_m: float

    FAMILY: ClassVar[str] = "step"
    FORM: ClassVar[str] = "step:x=X,height=H  (m; H < 0 steps down)"
    KIND: ClassVar[str] = "terrain"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("x_m", "x"), _Param("height_m", "height"))

    @property
    def name(self) -> str:
        return self.spec()

    def validate(self) -> None:
        if abs(self.height_m) > 2.0:
            raise ValueError(f"H must lie within +-2 m, got {self.height_m:g}")

    def height(self, x, y):
        h = np.where(np.asarray(x) >= self.x_m, self.height_m, 0.0) + 0.0 * np.asarray(y)
        return float(h) if h.ndim == 0 else h

    def edit(self, spec, x_max_m: float, y_half_m: float) -> None:
        plane = _ground_plane(spec)
        x_end = max(x_max_m, self.x_m + 1.0)
        if self.height_m >= 0.0:
            _flat_box(spec, plane, "terrain_step", self.x_m, x_end, self.height_m, -TERRAIN_DEPTH_M)
        else:
            plane.pos = [plane.pos[0], plane.pos[1], self.height_m]
            _flat_box(
                spec, plane, "terrain_step", self.x_m - _FAR_BACK_M, self.x_m, 0.0, self.height_m - TERRAIN_DEPTH_M
            )


@dataclass(frozen=True)
class Slope(Terrain, Disturbance):
    """A ramp from x = ``x_m`` (default 1 m) on, rising at ``degrees`` (falling for negative)."""

    degrees: float
    x_m: float = 1.0

    FAMILY: ClassVar[str] = "slope"
    FORM: ClassVar[str] = "slope:DEG[,x=X]  (a ramp from x = X, default 1 m; DEG < 0 goes down)"
    KIND: ClassVar[str] = "terrain"
    PARAMS: ClassVar[tuple[_Param, ...]] = (_Param("degrees", None, label="DEG"), _Param("x_m", "x", default=1.0))

    @property
    def name(self) -> str:
        return self.spec()

    def validate(self) -> None:
        if not abs(self.degrees) < 60.0:
            raise ValueError(f"DEG must lie within +-60, got {self.degrees:g}")

    def height(self, x, y):
        x = np.asarray(x, dtype=float)
        h = np.where(x >= self.x_m, (x - self.x_m) * math.tan(math.radians(self.degrees)), 0.0) + 0.0 * np.asarray(y)
        return float(h) if h.ndim == 0 else h

    def edit(self, spec, x_max_m: float, y_half_m: float) -> None:
        plane = _ground_plane(spec)
        th = math.radians(self.degrees)
        x_end = max(x_max_m, self.x_m + 1.0)
        length = (x_end - self.x_m) / math.cos(th)
        up = np.array([math.cos(th), 0.0, math.sin(th)])
        inward = np.array([math.sin(th), 0.0, -math.cos(th)])
        corner = np.array([self.x_m, 0.0, 0.0])
        center = corner + 0.5 * length * up + 0.5 * TERRAIN_DEPTH_M * inward
        _add_ground_box(
            spec, plane, "terrain_slope", center, (0.5 * length, TRACK_HALF_WIDTH_M, 0.5 * TERRAIN_DEPTH_M), th
        )
        if th < 0.0:  # the plane would stand above a falling ramp: lower it, and carry the flat part on a box
            z_low = (x_end - self.x_m) * math.tan(th) - TERRAIN_DEPTH_M
            plane.pos = [plane.pos[0], plane.pos[1], z_low]
            _flat_box(spec, plane, "terrain_flat", self.x_m - _FAR_BACK_M, self.x_m, 0.0, z_low)


#: number of cosines of a rough terrain
ROUGH_WAVES = 16


@dataclass(frozen=True)
class Rough(Terrain, Disturbance):
    """A random height field from x = ``x_m`` (default 1 m) on: a sum of 16 cosines of random
    direction and phase, wavelengths 0.7-1.4 ``wavelength_m``, scaled to the RMS height of a single
    cosine of amplitude ``amplitude_m`` (A / sqrt 2; peaks reach about 2.5 A), faded in over one
    wavelength. Built as a MuJoCo height field with cells of at most wavelength / 32."""

    amplitude_m: float
    wavelength_m: float = 0.5
    seed: int = 0
    x_m: float = 1.0

    FAMILY: ClassVar[str] = "rough"
    FORM: ClassVar[str] = "rough:amplitude=A[,wavelength=L][,seed=S][,x=X]  (m; from x = X, default 1 m)"
    KIND: ClassVar[str] = "terrain"
    PARAMS: ClassVar[tuple[_Param, ...]] = (
        _Param("amplitude_m", "amplitude"),
        _Param("wavelength_m", "wavelength", default=0.5),
        _Param("seed", "seed", default=0, integer=True),
        _Param("x_m", "x", default=1.0),
    )

    @property
    def name(self) -> str:
        return self.spec()

    def validate(self) -> None:
        if self.amplitude_m < 0.0 or self.amplitude_m > 1.0:
            raise ValueError(f"A must lie in [0, 1] m, got {self.amplitude_m:g}")
        if not 0.05 <= self.wavelength_m <= 20.0:
            raise ValueError(f"L must lie in [0.05, 20] m, got {self.wavelength_m:g}")
        if self.seed < 0:
            raise ValueError(f"S must be >= 0, got {self.seed}")

    def _waves(self):
        rng = np.random.default_rng(self.seed)
        direction = rng.uniform(0.0, 2.0 * math.pi, ROUGH_WAVES)
        k = 2.0 * math.pi / (self.wavelength_m * rng.uniform(0.7, 1.4, ROUGH_WAVES))
        phase = rng.uniform(0.0, 2.0 * math.pi, ROUGH_WAVES)
        amp = self.amplitude_m / math.sqrt(ROUGH_WAVES)  # RMS of the sum = A / sqrt(2)
        return k * np.cos(direction), k * np.sin(direction), phase, amp

    def height(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        kx, ky, phase, amp = self._waves()
        arg = x[..., None] * kx + y[..., None] * ky + phase
        h = amp * np.cos(arg).sum(axis=-1)
        s = np.clip((x - self.x_m) / self.wavelength_m, 0.0, 1.0)
        h = h * s * s * (3.0 - 2.0 * s)  # smoothstep fade-in
        return float(h) if h.ndim == 0 else h

    def cell_m(self) -> float:
        return min(0.02, self.wavelength_m / 32.0)

    def edit(self, spec, x_max_m: float, y_half_m: float) -> None:
        plane = _ground_plane(spec)
        cell = self.cell_m()
        x_end = max(x_max_m, self.x_m + 2.0 * self.wavelength_m)
        ncol = int(math.ceil((x_end - self.x_m) / cell)) + 1
        nrow = int(math.ceil(2.0 * y_half_m / cell)) + 1
        xs = self.x_m + cell * np.arange(ncol)
        ys = -0.5 * cell * (nrow - 1) + cell * np.arange(nrow)
        h = self.height(xs[None, :], ys[:, None])  # rows along y, columns along x (MuJoCo's layout)
        lo, hi = float(h.min()), float(h.max())
        span = max(hi - lo, 1e-6)
        field = spec.add_hfield(
            name="terrain_rough",
            size=[0.5 * (xs[-1] - xs[0]), 0.5 * (ys[-1] - ys[0]), span, TERRAIN_DEPTH_M],
            nrow=nrow,
            ncol=ncol,
        )
        field.userdata = ((h - lo) / span).ravel().tolist()
        import mujoco

        spec.worldbody.add_geom(
            name="terrain_rough",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="terrain_rough",
            pos=[0.5 * (xs[0] + xs[-1]), 0.0, lo],
            friction=list(plane.friction),
            solref=list(plane.solref),
            solimp=list(plane.solimp),
            condim=plane.condim,
            rgba=[0.35, 0.45, 0.5, 1.0],
        )
        z_low = lo - TERRAIN_DEPTH_M
        plane.pos = [plane.pos[0], plane.pos[1], z_low]
        _flat_box(spec, plane, "terrain_flat", self.x_m - _FAR_BACK_M, self.x_m, 0.0, z_low)


# ----------------------------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------------------------

FAMILIES: dict[str, type[Disturbance]] = {
    cls.FAMILY: cls
    for cls in (
        Push,
        Mass,
        Com,
        Step,
        Slope,
        Rough,
        Friction,
        Latency,
        Imu,
        Encoder,
        ContactDelay,
        Lag,
        ForceGain,
        Supply,
    )
}


def parse(text: str) -> Disturbance:
    """One disturbance from its SPEC (``family:values``); a bad SPEC raises one
    :class:`DisturbanceError` line naming the bad part and the family's form."""
    if not isinstance(text, str) or ":" not in text:
        raise DisturbanceError(f"bad disturbance {text!r}: expected FAMILY:VALUES; families: {', '.join(FAMILIES)}")
    family, body = text.split(":", 1)
    cls = FAMILIES.get(family.strip())
    if cls is None:
        raise DisturbanceError(
            f"unknown disturbance family {family!r} in {text!r}; valid choices: {', '.join(FAMILIES)}"
        )

    def bad(why: str) -> DisturbanceError:
        return DisturbanceError(f"bad disturbance {text!r}: {why}; form: {cls.FORM}")

    keyed = {p.key: p for p in cls.PARAMS if p.key is not None}
    positional = [p for p in cls.PARAMS if p.key is None]
    values: dict[str, list[str]] = {}
    current: _Param | None = None
    pos_index = 0
    for token in (s.strip() for s in body.split(",")) if body.strip() else ():
        if not token:
            raise bad("empty value")
        if "=" in token:
            key, val = (s.strip() for s in token.split("=", 1))
            if key not in keyed:
                raise bad(f"unknown key {key!r} (valid keys: {', '.join(keyed) or 'none'})")
            if key in values:
                raise bad(f"key {key!r} given twice")
            current = keyed[key]
            values[key] = [val]
            continue
        if current is not None and current.key is not None and len(values[current.key]) < current.count[1]:
            values[current.key].append(token)
            continue
        while (
            pos_index < len(positional)
            and len(values.get(positional[pos_index].attr, ())) >= positional[pos_index].count[1]
        ):
            pos_index += 1
        if pos_index >= len(positional):
            raise bad(f"unexpected value {token!r}")
        p = positional[pos_index]
        values.setdefault(p.attr, []).append(token)
        current = p
    kwargs = {}
    for p in cls.PARAMS:
        raw = values.get(p.key if p.key is not None else p.attr)
        label = p.label or p.key or p.attr
        if raw is None:
            if p.default is _REQUIRED:
                raise bad(f"missing {label}")
            continue
        if not p.count[0] <= len(raw) <= p.count[1]:
            raise bad(f"{label} takes {p.count[0]} to {p.count[1]} numbers, got {len(raw)}")
        nums = []
        for r in raw:
            try:
                x = float(r)
            except ValueError:
                raise bad(f"{label} must be a number, got {r!r}") from None
            if not math.isfinite(x):
                raise bad(f"{label} must be finite, got {r!r}")
            if p.integer:
                if x != int(x):
                    raise bad(f"{label} must be a whole number, got {r!r}")
                x = int(x)
            nums.append(x)
        kwargs[p.attr] = tuple(nums) if p.count[1] > 1 else nums[0]
    dist = cls(**kwargs)
    try:
        dist.validate()
    except ValueError as exc:
        raise bad(str(exc)) from None
    return dist


def parse_all(texts) -> tuple[Disturbance, ...]:
    """Every ``--disturb`` SPEC, checked together: at most one terrain, each non-push family once."""
    out = tuple(d if isinstance(d, Disturbance) else parse(d) for d in (texts or ()))
    check_together(out)
    return out


def check_together(disturbances) -> None:
    terrains = [d.spec() for d in disturbances if d.KIND == "terrain"]
    if len(terrains) > 1:
        raise DisturbanceError(f"at most one terrain (step, slope or rough) per run, got {', '.join(terrains)}")
    seen: dict[str, str] = {}
    for d in disturbances:
        if d.KIND != "push" and d.FAMILY in seen:
            raise DisturbanceError(f"disturbance family {d.FAMILY!r} given twice ({seen[d.FAMILY]}, {d.spec()})")
        seen[d.FAMILY] = d.spec()


def check_robot(disturbances, robot) -> None:
    for d in disturbances:
        d.check_robot(robot)


def terrain_of(disturbances) -> Terrain:
    for d in disturbances:
        if d.KIND == "terrain":
            return d
    return FLAT


def forms() -> str:
    """Every family's form, one per line (for ``--help``)."""
    return "\n".join(cls.FORM for cls in FAMILIES.values())
