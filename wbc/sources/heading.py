"""The heading frame: where a steered run is going, and the one place its convention lives.

A steering command (:class:`Steering`) is a yaw rate ``W`` (rad/s) and a lateral speed ``VY`` (m/s)
applied from ``start_s`` on (the time the speed set-point is first reached). The heading frame turns
about the world's vertical: its yaw integrates the commanded rate (``psi(t) = W max(0, t - start_s)``
while the trunk keeps up; the frame waits for a trunk more than ``max_yaw_lead_rad`` behind,
:class:`HeadingFrame`), its x axis ``h = (cos psi, sin psi, 0)`` is "forward" (the speed
profile's speed is along it), its y axis ``n = (-sin psi, cos psi, 0)`` "left", z is the world's.

Its origin is a point ``c`` on the commanded path kept abreast of the trunk (:meth:`HeadingFrame.update`):
each tick it moves by the trunk's measured progress along ``h`` (forward position stays free, as the
sources treat it: the speed is tracked, not x) and by ``VY dt`` along ``n``; the trunk's offset from
the path is ``d = (p - c) . n``. With no command the frame's axes are the world's (psi = 0) and its
path a line along x that shifts with a trunk more than ``straight_offset_m`` off it (by default inf:
the world's x axis, ``d`` the trunk's y; under the MPC 0, ``MpcSettings.straight_offset_m``: abreast
of the trunk, so that a straight run's lateral position is free like its forward position and only
its lateral speed is tracked). Legs without abduction can move the trunk sideways over their stance
feet only by rolling it: a trunk drifting off the world's axis (the free-root gallop's 0.004-0.005 rad
of yaw at 3 m/s, 4-14 cm in 20 s) was pulled back by rolling it 0.4 rad per metre off until its lone
stances broke (docs/mpc.md, "The free-root gallop for 20 s, session 11").

A reference source writes its references in the heading frame (the gait's or template's trajectory,
as if running straight along x) and rotates them into the world here (:func:`yaw_matrix`,
:meth:`HeadingFrame.trunk_reference`): position ``c + Rz(psi) p_H``, velocity ``Rz(psi) (v_H + VY y)``,
orientation ``Rz(psi) R_H``, angular velocity ``Rz(psi) w_H + W z``, accelerations with the turning
frame's ``W z x`` terms; over a horizon the frame is predicted by :func:`predict_path` (for constant
``W`` and speeds an exact arc: the path is a circle of radius ``v / W``). This is the design of MIT
Cheetah 3's convex MPC (references and footholds from a velocity command, rotated by the yaw).

A turn also banks the frame (:func:`bank_angle`, :func:`banked_matrix`): the source's orientation, feet
relative to the trunk and nominal forces are taken in ``Rz(psi) Rx(bank)``, the roll of a coordinated
turn ``-atan(v W / g)``, so that the legs' forces along the trunk's vertical carry the centripetal
acceleration. Legs without abduction (the pantograph's) can push only in the trunk's sagittal plane:
a level trunk turning at 3 m/s and 0.5 rad/s needs 0.15 m g of sideways force that none of their
actuators makes (see docs/mpc.md, "Turning").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ocp.templates.conventions import GRAVITY_M_S2

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Steering:
    """A steering command: turn at ``yaw_rate_rad_s`` (rad/s, positive to the left) and move sideways at
    ``lateral_speed_m_s`` (m/s along the heading frame's y, positive to the left), both from
    ``start_s`` (s) on."""

    yaw_rate_rad_s: float = 0.0
    lateral_speed_m_s: float = 0.0
    start_s: float = 0.0
    #: both rise linearly from 0 to the command over this long (s; 0: a step)
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        from wbc import WbcError

        for name in ("yaw_rate_rad_s", "lateral_speed_m_s", "start_s", "ramp_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float | np.floating) and math.isfinite(value)):
                raise WbcError(f"steering {name} must be a finite number, got {value!r}")
        if self.ramp_s < 0.0:
            raise WbcError(f"steering ramp_s must be >= 0 s, got {self.ramp_s!r}")

    def fraction(self, t: float | np.ndarray) -> float | np.ndarray:
        """How much of the command applies at ``t``: 0 before ``start_s``, then rising linearly to 1 over
        ``ramp_s``."""
        if self.ramp_s == 0.0:
            if np.ndim(t) == 0:
                return 1.0 if t >= self.start_s else 0.0
            return np.where(np.asarray(t) >= self.start_s, 1.0, 0.0)
        x = np.clip((np.asarray(t, dtype=float) - self.start_s) / self.ramp_s, 0.0, 1.0)
        return float(x) if np.ndim(t) == 0 else x

    @property
    def active(self) -> bool:
        """Anything to steer (False: the heading frame stays the world's)."""
        return self.yaw_rate_rad_s != 0.0 or self.lateral_speed_m_s != 0.0

    def yaw_rate(self, t: float | np.ndarray) -> float | np.ndarray:
        """Commanded yaw rate at ``t`` (rad/s; one per entry of an array of times)."""
        return self.yaw_rate_rad_s * self.fraction(t)

    def lateral_speed(self, t: float | np.ndarray) -> float | np.ndarray:
        """Commanded lateral speed at ``t`` (m/s, heading frame; one per entry of an array of times)."""
        return self.lateral_speed_m_s * self.fraction(t)

    def yaw(self, t: np.ndarray | float) -> np.ndarray | float:
        """The heading's yaw at ``t`` (rad, not wrapped): ``W max(0, t - start_s)`` less the ramp's
        ``W ramp_s / 2``, the integral of :meth:`yaw_rate`."""
        tau = np.maximum(0.0, np.asarray(t, dtype=float) - self.start_s)
        r = self.ramp_s
        return self.yaw_rate_rad_s * (np.where(tau < r, 0.5 * tau * tau / r, tau - 0.5 * r) if r > 0.0 else tau)


def yaw_matrix(psi: float | np.ndarray) -> np.ndarray:
    """``Rz(psi)`` (3 x 3), or one per entry of an array of yaws (..., 3, 3)."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros((*psi.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    R[..., 2, 2] = 1.0
    return R


def bank_angle(speed_m_s: float | np.ndarray, yaw_rate_rad_s: float | np.ndarray, gravity_m_s2: float = GRAVITY_M_S2):
    """The roll (rad, about the heading frame's x) of a coordinated turn at forward speed ``v`` and yaw
    rate ``W``: ``-atan(v W / g)``, the tilt at which a force along the trunk's vertical carries the
    turn's centripetal acceleration ``v W`` with the weight (a left turn, ``W > 0``, banks to the left:
    the trunk's z axis leans inwards, a negative roll). One per entry of arrays of speeds and rates."""
    return -np.arctan(np.asarray(speed_m_s, dtype=float) * np.asarray(yaw_rate_rad_s, dtype=float) / gravity_m_s2)


def banked_matrix(psi: float | np.ndarray, bank_rad: float | np.ndarray) -> np.ndarray:
    """``Rz(psi) Rx(bank)`` (3 x 3, or one per entry of arrays of yaws and banks): the banked heading
    frame of a turn (:func:`bank_angle`), in which a source's references are the straight run's."""
    psi, bank = np.broadcast_arrays(np.asarray(psi, dtype=float), np.asarray(bank_rad, dtype=float))
    if not bank.any():  # a run that does not turn: exactly the yaw
        return yaw_matrix(psi)
    c, s = np.cos(bank), np.sin(bank)
    Rx = np.zeros((*bank.shape, 3, 3))
    Rx[..., 0, 0] = 1.0
    Rx[..., 1, 1], Rx[..., 1, 2] = c, -s
    Rx[..., 2, 1], Rx[..., 2, 2] = s, c
    return yaw_matrix(psi) @ Rx


def turn(psi: float | np.ndarray, bank_rad: float | np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Banked-heading-frame ``vectors`` (..., 3) in the world: ``Rz(psi) Rx(bank) v`` (``psi`` and
    ``bank`` one each, or one per leading row of ``vectors``, as :func:`rotate`); no bank: :func:`rotate`."""
    bank = np.asarray(bank_rad, dtype=float)
    if not bank.any():
        return rotate(psi, vectors)
    vectors = np.asarray(vectors, dtype=float)
    c, s = np.cos(bank), np.sin(bank)
    while c.ndim and c.ndim < vectors.ndim - 1:
        c, s = c[..., None], s[..., None]
    out = np.empty(np.broadcast_shapes(vectors.shape, np.shape(c) + (3,)))
    out[..., 0] = vectors[..., 0]
    out[..., 1] = c * vectors[..., 1] - s * vectors[..., 2]
    out[..., 2] = s * vectors[..., 1] + c * vectors[..., 2]
    return rotate(psi, out)


def rotate(psi: float | np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Heading-frame ``vectors`` (..., 3) in the world: ``Rz(psi) v`` (``psi`` one yaw, or one per
    leading row of ``vectors``; rows of feet: (N, n_feet, 3) with N yaws)."""
    vectors = np.asarray(vectors, dtype=float)
    psi = np.asarray(psi, dtype=float)
    if not psi.any() and psi.ndim <= vectors.ndim - 1:  # a run that does not turn: exactly the identity
        return vectors.copy()
    c, s = np.cos(psi), np.sin(psi)
    while c.ndim and c.ndim < vectors.ndim - 1:
        c, s = c[..., None], s[..., None]
    out = np.empty(np.broadcast_shapes(vectors.shape, np.shape(c) + (3,)))
    out[..., 0] = c * vectors[..., 0] - s * vectors[..., 1]
    out[..., 1] = s * vectors[..., 0] + c * vectors[..., 1]
    out[..., 2] = vectors[..., 2]
    return out


def steered_offsets(offsets_m: np.ndarray, yaw_rate_rad_s: float | np.ndarray, stance_s: np.ndarray) -> np.ndarray:
    """Feet's offsets from the trunk (n_feet, 3, world axes; or (N, n_feet, 3) with one yaw rate per
    row) turned on about the vertical by the yaw the heading makes over half of each foot's stance,
    ``W T_stance / 2`` (MIT Cheetah's foothold rule for a turn): a foot lands where its hip will be
    half-way through the stance, so each leg's stroke is centred on it while the trunk turns (the inner
    leg of a pair sweeps ``2 b W T_stance`` less than the outer, ``b`` the hips' half-width). A leg
    without abduction can take only the rule's fore-aft part: the pair lands staggered, the inner foot
    ``2 b sin(W T_stance / 2)`` behind. ``stance_s``: (n_feet,) stance durations (s); no turn: the
    offsets unchanged."""
    rate = np.asarray(yaw_rate_rad_s, dtype=float)
    if not rate.any():
        return np.array(offsets_m, dtype=float)
    stance = np.asarray(stance_s, dtype=float)
    delta = (rate[..., None] if rate.ndim else rate) * 0.5 * stance
    return rotate(np.broadcast_to(delta, np.shape(offsets_m)[:-1]), offsets_m)


def unwrap_near(yaw: np.ndarray, target: float) -> np.ndarray:
    """``yaw`` (a sequence of angles, rad) made continuous and shifted by whole turns so that its first
    entry is within pi of ``target`` (a measured yaw from ``atan2``)."""
    yaw = np.unwrap(np.asarray(yaw, dtype=float))
    return yaw + 2.0 * math.pi * round((target - yaw[0]) / (2.0 * math.pi))


class Path(NamedTuple):
    """The heading frame predicted over a horizon: at the start of each of ``steps`` steps and the end
    of the last (``steps + 1`` rows)."""

    #: (N + 1,) yaw (rad)
    yaw_rad: np.ndarray
    #: (N + 1,) yaw rate (rad/s)
    yaw_rate_rad_s: np.ndarray
    #: (N + 1, 3) the path's point (origin of the frame; z 0)
    origin_m: np.ndarray


def predict_path(
    steering: Steering,
    t: float,
    yaw_rad: float,
    origin_m: np.ndarray,
    dt_s: float,
    steps: int,
    forward_m_s: np.ndarray | float,
    lateral_m_s: np.ndarray | float | None = None,
) -> Path:
    """The frame from now (``t``, its yaw ``yaw_rad``, its origin at ``origin_m``) over ``steps`` of
    ``dt_s``: the yaw turning at the command's rate, the origin moving at ``forward_m_s`` along ``h``
    and ``lateral_m_s`` (None: the command's) along ``n`` over each step (scalars or one per step).
    Each step is integrated as the arc it is when the yaw rate and speeds are constant over it (chord
    ``dt sinc(W dt / 2)`` along the mid-step heading): a constant command gives points on a circle of
    radius ``|v| / W``."""
    ts = t + np.arange(steps + 1) * dt_s
    turns = steering.yaw_rate(ts[:-1] + 0.5 * dt_s) * dt_s
    yaw = float(yaw_rad) + np.concatenate([[0.0], np.cumsum(turns)])
    rate = steering.yaw_rate(ts)
    fwd = np.broadcast_to(np.asarray(forward_m_s, dtype=float), (steps,))
    if lateral_m_s is None:
        lat = steering.lateral_speed(ts[:-1] + 0.5 * dt_s)
    else:
        lat = np.broadcast_to(np.asarray(lateral_m_s, dtype=float), (steps,))
    turn = np.diff(yaw)  # the yaw each step turns by
    chord = dt_s * np.sinc(turn / (2.0 * math.pi))  # np.sinc(x) = sin(pi x) / (pi x)
    mid = yaw[:-1] + 0.5 * turn
    step = rotate(mid, np.stack([fwd * chord, lat * chord, np.zeros(steps)], axis=1))
    origin = np.asarray(origin_m, dtype=float)[None] + np.concatenate([np.zeros((1, 3)), np.cumsum(step, axis=0)])
    origin[:, 2] = 0.0
    return Path(yaw, rate, origin)


@dataclass
class TrunkReference:
    """A trunk reference in the world (what :meth:`HeadingFrame.trunk_reference` returns): position (m),
    rotation, velocity and acceleration [linear; angular] (m/s, rad/s; m/s^2, rad/s^2)."""

    position_m: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class HeadingFrame:
    """The heading frame of one run (module docstring): its yaw integrating the command, its origin
    on the path abreast of the measured trunk. :meth:`update` once per tick, before the references
    are rotated.

    While steering, the frame is on a leash: its yaw stays within ``max_yaw_lead_rad`` of the trunk's
    and the trunk within ``max_offset_m`` of the path (the frame waits, or the path shifts, beyond);
    without a command its yaw stays the world's and the trunk within ``straight_offset_m`` of a path
    along x (module docstring). As in MIT
    Cheetah 3's reference, which re-starts the yaw from the measured one: without it an error the
    legs cannot take out at once (the legs of the pantograph have no abduction: a front stance can
    yaw the trunk only about its feet, which moves the CoM outwards) grows while the frame turns on,
    and the trunk task asks for it all back (free-root 3 m/s bound at 0.2 rad/s: 0.11 rad and 0.11 m
    behind after 0.8 s, the QP's lateral acceleration 14 m/s^2; it fell at 3.1 s)."""

    def __init__(
        self,
        steering: Steering | None = None,
        max_yaw_lead_rad: float = 0.05,
        max_offset_m: float = 0.05,
        straight_offset_m: float = math.inf,
    ) -> None:
        self.steering = steering or Steering()
        self.max_yaw_lead_rad = max_yaw_lead_rad
        self.max_offset_m = max_offset_m
        #: without a command, how far the trunk may be off the path (a line along the world's x) before
        #: the path shifts with it (m; 0: abreast of the trunk, the MPC's; inf: never, the world's x axis)
        self.straight_offset_m = straight_offset_m
        self.reset()

    def reset(self) -> None:
        self.t: float | None = None
        self.yaw_rad = 0.0
        self.yaw_rate_rad_s = 0.0
        self.lateral_speed_m_s = 0.0
        #: the path's point abreast of the trunk (world, z 0; None before the first update)
        self.origin_m: np.ndarray | None = None
        self._p = np.zeros(3)

    @property
    def forward(self) -> np.ndarray:
        """``h``: the frame's x axis in the world."""
        return np.array([math.cos(self.yaw_rad), math.sin(self.yaw_rad), 0.0])

    @property
    def left(self) -> np.ndarray:
        """``n``: the frame's y axis in the world."""
        return np.array([-math.sin(self.yaw_rad), math.cos(self.yaw_rad), 0.0])

    @property
    def rotation(self) -> np.ndarray:
        return yaw_matrix(self.yaw_rad)

    def update(self, t: float, position_m: np.ndarray, trunk_yaw_rad: float | None = None) -> None:
        """Advance to ``t`` with the trunk at ``position_m`` (world, m) and yawed by ``trunk_yaw_rad``
        (None: not leashed): the yaw by the command's rate, the origin by the trunk's progress along
        the mid-tick heading plus the commanded lateral motion, then back abreast of the trunk; both
        leashed (class docstring)."""
        s = self.steering
        p = np.array(position_m, dtype=float)
        p[2] = 0.0
        if self.origin_m is None:  # the path starts along the world's x axis, the trunk's offset its y
            self.origin_m = np.array([p[0], 0.0, 0.0])
        else:
            dt = t - self.t
            turn = s.yaw_rate(t - 0.5 * dt) * dt
            mid = self.yaw_rad + 0.5 * turn
            h = np.array([math.cos(mid), math.sin(mid), 0.0])
            n = np.array([-h[1], h[0], 0.0])
            self.origin_m = self.origin_m + float((p - self._p) @ h) * h + s.lateral_speed(t - 0.5 * dt) * dt * n
            self.yaw_rad += turn
        leashed = self.steering.active  # no command: the world's frame, whatever the trunk does
        if trunk_yaw_rad is not None and leashed:
            lead = (self.yaw_rad - trunk_yaw_rad + math.pi) % (2.0 * math.pi) - math.pi
            self.yaw_rad -= lead - min(max(lead, -self.max_yaw_lead_rad), self.max_yaw_lead_rad)
        self.t = t
        self.yaw_rate_rad_s = s.yaw_rate(t)
        self.lateral_speed_m_s = s.lateral_speed(t)
        n = self.left
        d = float((p - self.origin_m) @ n)
        limit = self.max_offset_m if leashed else self.straight_offset_m
        d = min(max(d, -limit), limit)
        self.origin_m = p - d * n
        self._p = p

    def lateral_offset_m(self, position_m: np.ndarray) -> float:
        """``d``: how far left of the path ``position_m`` is (m)."""
        return float((np.asarray(position_m, dtype=float) - self.origin_m) @ self.left)

    def trunk_reference(
        self,
        position_m: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray,
        acceleration: np.ndarray,
        measured_m: np.ndarray,
        bank_rad: float = 0.0,
    ) -> TrunkReference:
        """A heading-frame trunk reference in the world. ``position_m`` (its x free: the trunk's
        ``measured_m`` along ``h`` is kept), ``rotation`` and ``velocity``/``acceleration`` [linear;
        angular] are the source's as if running straight along x; the command's lateral speed is added
        to the linear velocity, its yaw rate to the angular one, and the turning frame's ``W z x``
        to the accelerations (the centripetal acceleration ``W z x v`` of a turn); the orientation is
        ``rotation`` in the banked frame ``Rz(psi) Rx(bank_rad)`` (:func:`bank_angle`: leaning into the
        turn)."""
        psi, w = self.yaw_rad, self.yaw_rate_rad_s
        n = self.left
        p = np.asarray(measured_m, dtype=float).copy()
        p += (float(position_m[1]) - self.lateral_offset_m(measured_m)) * n
        p[2] = position_m[2]
        v_lin = np.array(velocity[:3], dtype=float)
        v_lin[1] += self.lateral_speed_m_s
        v = np.concatenate([rotate(psi, v_lin), rotate(psi, velocity[3:]) + w * _Z])
        a = np.concatenate([rotate(psi, acceleration[:3]), rotate(psi, acceleration[3:])])
        if w != 0.0:
            a[:3] += w * np.cross(_Z, v[:3])
            a[3:] += w * np.cross(_Z, v[3:])
        return TrunkReference(p, banked_matrix(psi, bank_rad) @ rotation, v, a)
