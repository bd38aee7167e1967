"""Single-rigid-body dynamics of a legged robot: the trunk with the legs' mass lumped in.

The whole robot is one rigid body with its total mass, its centre of mass (CoM) and its composite
inertia at the standing pose (:func:`robots.inertia.composite_inertia`, from Pinocchio; the
pantograph's legs are 6 of its 75 kg, so the lumped body moves almost as the robot does). The
ground pushes on it at the stance feet's contact points with forces ``f_i`` (world frame, N):

    p' = v                                         CoM position (world, m)
    Theta' = E(Theta)^-1 omega                     Z-Y-X Euler angles (roll, pitch, yaw; rad)
    v' = sum_i f_i / m + g                         CoM velocity (world, m/s)
    I_w omega' + omega x I_w omega = sum_i r_i x f_i     angular velocity (world, rad/s)

with ``R = Rz(yaw) Ry(pitch) Rx(roll)`` the trunk's rotation, ``I_w = R I_b R^T`` and ``r_i`` a
foot's contact point relative to the CoM (world, m). As in MIT Cheetah 3's convex MPC (Di Carlo
et al. 2018) the contact points are parameters of each step (the contact plan's footholds relative
to the planned CoM), so the dynamics are linear in the forces; unlike it, the attitude terms are
linearised about the reference attitude of *each* step (:meth:`RigidBodyModel.linearise`: the exact
Jacobian, including how ``E`` and ``I_w`` turn with the attitude and the gyroscopic term), not
approximated by the yaw alone: a bound pitches by 0.2-0.3 rad within a stride.

The root kind restricts the model (:class:`Axes`): on rails (``root_kind.lateral_axes`` False) the
CoM moves in x and z and turns about y only, the feet push in x and z, and the rails take the rest;
the rotation rows are then ``(S I_w S^T) omega_s' = S (tau - omega x I_w omega)`` with ``S``
selecting the free axes (which gives ``I_yy pitch'' = tau_y`` in the sagittal plane).

Discretisation (:meth:`RigidBodyModel.discretise`): zero-order hold, forces constant over a step,
``x_{k+1} = A_d x_k + B_d f_k + c_d`` with ``[A_d B_d c_d]`` the top rows of the matrix exponential
of ``[[A B c], [0 0 0]] dt`` (exact for the linearised model), computed by a Taylor series with
scaling and squaring in numpy, all steps of a horizon at once.

State layout: ``x = [p_s, Theta_s, v_s, omega_s]`` with ``p_s`` the components of the CoM
position along :attr:`Axes.translation`, ``Theta_s`` the Euler angles about :attr:`Axes.rotation`,
and so on (12 values for the free root, 6 on rails).
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from ocp.templates.conventions import GRAVITY_M_S2
from robots.robot import Robot
from robots.roots import Root

#: the generated linearisation's name (in the compiled library)
FUNCTION_NAME = "cursorial_mpc_linearise"
#: the generated linearisation and zero-order hold's name (:meth:`RigidBodyModel.linearise_discrete`)
DISCRETE_FUNCTION_NAME = "cursorial_mpc_discretise"
#: the generated zero-order hold's fixed scaling and Taylor terms: exact to rounding while the
#: step's ``|A dt|_1 <= ZOH_MAX_NORM`` (``|A h|_1 <= 0.5`` after the squarings); beyond, the numpy path
ZOH_SQUARINGS = 5
ZOH_TERMS = 12
ZOH_MAX_NORM = 0.5 * 2.0**ZOH_SQUARINGS
#: where the generated linearisation runs (as the whole-body QP's ``WbcConfig.backend``)
BACKENDS = ("compiled", "casadi-vm")


def zoh_series(Ah, h: float, terms: int, squarings: int, eye, matmul):
    """``(Phi, Psi)`` of the zero-order hold over ``h 2^squarings`` from the scaled ``A h``: the Taylor
    series ``Psi / h = sum_k (A h)^k / (k + 1)!`` to ``terms`` terms by Horner's rule,
    ``I + A h / 2 (I + A h / 3 (... (I + A h / (K + 1))))``, ``Phi = I + A h Psi / h``, then squared
    back ``squarings`` times (``Psi' = Phi Psi + Psi``, ``Phi' = Phi Phi``). ``eye`` and ``matmul`` make
    it the readable numpy path (stacked points) or the generated CasADi one."""
    S = eye + Ah / (terms + 1)
    for k in range(terms, 1, -1):
        S = eye + matmul(Ah, S) / k
    Phi = eye + matmul(Ah, S)
    Psi = S * h
    for _ in range(squarings):
        Psi = matmul(Phi, Psi) + Psi
        Phi = matmul(Phi, Phi)
    return Phi, Psi


@dataclass(frozen=True)
class Axes:
    """Which world axes the single rigid body moves along and turns about (0 x, 1 y, 2 z; the Euler
    angles roll, pitch, yaw turn about x, y, z)."""

    translation: tuple[int, ...]
    rotation: tuple[int, ...]

    @classmethod
    def for_root(cls, root: Root) -> Axes:
        """All axes for a root with lateral axes; x, z and pitch (its rotation axes) on rails."""
        translation = (0, 1, 2) if root.lateral_axes else (0, 2)
        return cls(translation, tuple(root.rotation_axes))


@dataclass(frozen=True)
class Linearisation:
    """Continuous dynamics linearised at each step: ``x' = A x + B f + c`` (arrays over steps)."""

    #: (N, nx, nx)
    A: np.ndarray
    #: (N, nx, n_feet * nc): all feet's force components, foot after foot
    B: np.ndarray
    #: (N, nx)
    c: np.ndarray


@dataclass(frozen=True)
class DiscreteDynamics:
    """``x_{k+1} = A[k] x_k + B[k] f_k + c[k]`` over a step of ``dt_s`` (zero-order hold)."""

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    dt_s: float
    #: the generated zero-order hold that made these (its buffer holds them until its next call, where
    #: the compiled condensing reads them: :meth:`_Linearise.holds`); None: made otherwise
    source: object = field(default=None, repr=False, compare=False)


def euler_zyx(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) with ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (rad; pitch in [-pi/2, pi/2])."""
    pitch = math.asin(max(-1.0, min(1.0, -float(R[2, 0]))))
    roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
    yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    return np.array([roll, pitch, yaw])


def euler_zyx_many(R: np.ndarray) -> np.ndarray:
    """:func:`euler_zyx` of each of the rotations ``R`` (..., 3, 3): (..., 3)."""
    R = np.asarray(R, dtype=float)
    out = np.empty(R.shape[:-1])
    out[..., 0] = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    out[..., 1] = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    out[..., 2] = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return out


def rotation_from_rotvec(r: np.ndarray) -> np.ndarray:
    """The rotations (..., 3, 3) of rotation vectors ``r`` (..., 3; axis times angle, rad): Rodrigues'
    ``I + sin(a)/a [r]x + (1 - cos a)/a^2 [r]x^2`` (Pinocchio's ``exp3``), its coefficients by their
    series below 1e-4 rad."""
    r = np.asarray(r, dtype=float)
    a2 = np.einsum("...i,...i->...", r, r)
    a = np.sqrt(a2)
    small = a < 1e-4
    safe = np.where(small, 1.0, a)
    sinc = np.where(small, 1.0 - a2 / 6.0, np.sin(safe) / safe)
    cosc = np.where(small, 0.5 - a2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    K = np.zeros((*r.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -r[..., 2], r[..., 1]
    K[..., 1, 0], K[..., 1, 2] = r[..., 2], -r[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -r[..., 1], r[..., 0]
    return np.eye(3) + sinc[..., None, None] * K + cosc[..., None, None] * (K @ K)


def rotation_zyx(euler: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of ``euler`` = (roll, pitch, yaw) (rad)."""
    return np.array(_rotation_zyx(np.asarray(euler, dtype=float), np), dtype=float)


def _rotation_zyx(e, lib):
    cr, sr = lib.cos(e[0]), lib.sin(e[0])
    cp, sp = lib.cos(e[1]), lib.sin(e[1])
    cy, sy = lib.cos(e[2]), lib.sin(e[2])
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


@dataclass(frozen=True, eq=False)
class RigidBodyModel:
    """The single rigid body of one robot and root (SI units; see the module docstring)."""

    mass_kg: float
    #: rotational inertia about the CoM in the trunk frame (3 x 3, kg m^2)
    inertia_kg_m2: np.ndarray
    #: where the CoM sits in the trunk frame (m): p_com = p_trunk + R com_in_trunk
    com_in_trunk_m: np.ndarray
    axes: Axes
    n_feet: int
    #: hip-to-foot length of the robot's leg (m): the length of the Froude units (:mod:`wbc.mpc.horizon`)
    leg_length_m: float
    #: the robot's ground friction coefficient
    friction: float
    #: radius of the foot spheres (m): contact points sit this far below the foot frames
    foot_radius_m: float = 0.0
    gravity_m_s2: float = GRAVITY_M_S2
    #: where the linearisation runs (:data:`BACKENDS`): compiled C (cached), or CasADi's virtual machine
    backend: str = "compiled"

    def __post_init__(self) -> None:
        from wbc import WbcError

        if self.backend not in BACKENDS:
            from robots.errors import choices_message

            raise WbcError(choices_message("backend", self.backend, BACKENDS))

    @classmethod
    def from_robot(cls, robot: Robot, backend: str = "compiled") -> RigidBodyModel:
        """The robot's total mass and composite inertia at its standing pose, its root's axes."""
        from robots.inertia import composite_inertia

        body = composite_inertia(robot)
        return cls(
            mass_kg=body.mass_kg,
            inertia_kg_m2=body.inertia_in_trunk_kg_m2,
            com_in_trunk_m=body.com_in_trunk_m,
            axes=Axes.for_root(robot.root_kind),
            n_feet=len(robot.feet),
            leg_length_m=robot.leg_rest_length_m,
            friction=robot.friction,
            foot_radius_m=robot.foot_radius_m,
            backend=backend,
        )

    # -- layout (fixed by the axes: computed once, read several times a plan) --
    @functools.cached_property
    def n_translation(self) -> int:
        return len(self.axes.translation)

    @functools.cached_property
    def n_rotation(self) -> int:
        return len(self.axes.rotation)

    @functools.cached_property
    def nx(self) -> int:
        return 2 * (self.n_translation + self.n_rotation)

    @functools.cached_property
    def nc(self) -> int:
        """Force components per foot (the translation axes)."""
        return self.n_translation

    @functools.cached_property
    def position(self) -> slice:
        return slice(0, self.n_translation)

    @functools.cached_property
    def attitude(self) -> slice:
        return slice(self.n_translation, self.n_translation + self.n_rotation)

    @functools.cached_property
    def velocity(self) -> slice:
        n = self.n_translation + self.n_rotation
        return slice(n, n + self.n_translation)

    @functools.cached_property
    def angular_velocity(self) -> slice:
        n = 2 * self.n_translation + self.n_rotation
        return slice(n, self.nx)

    @functools.cached_property
    def every_axis(self) -> bool:
        """Whether the model has all three translation and rotation axes (the free root): its
        components are the world's, in order."""
        return self.axes.translation == (0, 1, 2) and self.axes.rotation == (0, 1, 2)

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    # -- states in physical terms (3-D) --
    def state(
        self,
        position_m: np.ndarray,
        euler_rad: np.ndarray,
        velocity_m_s: np.ndarray,
        angular_velocity_rad_s: np.ndarray,
    ) -> np.ndarray:
        """The state vector of 3-D quantities (world frame; Euler angles roll, pitch, yaw), or of rows of them."""
        if self.every_axis:
            return np.concatenate((position_m, euler_rad, velocity_m_s, angular_velocity_rad_s), axis=-1)
        t, r = list(self.axes.translation), list(self.axes.rotation)
        parts = (
            np.asarray(position_m)[..., t],
            np.asarray(euler_rad)[..., r],
            np.asarray(velocity_m_s)[..., t],
            np.asarray(angular_velocity_rad_s)[..., r],
        )
        return np.concatenate(parts, axis=-1)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, euler, velocity, angular velocity) as 3-vectors (rows for rows of states), the
        axes the model does not have at zero."""
        x = np.asarray(x)
        if self.every_axis:
            return x[..., 0:3].copy(), x[..., 3:6].copy(), x[..., 6:9].copy(), x[..., 9:12].copy()
        out = [np.zeros((*x.shape[:-1], 3)) for _ in range(4)]
        t, r = list(self.axes.translation), list(self.axes.rotation)
        out[0][..., t] = x[..., self.position]
        out[1][..., r] = x[..., self.attitude]
        out[2][..., t] = x[..., self.velocity]
        out[3][..., r] = x[..., self.angular_velocity]
        return out[0], out[1], out[2], out[3]

    def forces_3d(self, f: np.ndarray) -> np.ndarray:
        """Forces of the model's components (..., n_feet * nc or n_feet, nc) as 3-D (..., n_feet, 3)."""
        f = np.asarray(f)
        f = f.reshape(*f.shape[: -1 if f.shape[-1] == self.n_feet * self.nc else -2], self.n_feet, self.nc)
        out = np.zeros((*f.shape[:-1], 3))
        out[..., list(self.axes.translation)] = f
        return out

    def state_from_robot(self, robot: Robot, q: np.ndarray, v: np.ndarray, data=None) -> np.ndarray:
        """The measured state: the robot's CoM position and velocity (Pinocchio, world), the trunk's
        Euler angles and angular velocity (world)."""
        import pinocchio as pin

        model = robot.model
        data = model.createData() if data is None else data
        pin.centerOfMass(model, data, q, v)
        pin.updateFramePlacements(model, data)
        fid = model.getFrameId(robot.trunk_frame, pin.FrameType.BODY)
        R = data.oMf[fid].rotation
        omega = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).angular
        return self.state(data.com[0], euler_zyx(R), data.vcom[0], omega)

    def state_from_terms(self, terms) -> np.ndarray:
        """The measured state from a controller's tick terms (CoM and its velocity, the trunk's
        rotation and world angular velocity): :meth:`state_from_robot` without Pinocchio."""
        return self.state(terms.com, euler_zyx(terms.trunk_rotation), terms.vcom, terms.trunk_velocity[3:])

    def contact_points(self, robot: Robot, q: np.ndarray, data=None) -> np.ndarray:
        """The feet's contact points (foot centres ``foot_radius_m`` below, flat ground) relative to
        the CoM, world frame (n_feet x 3, m)."""
        import pinocchio as pin

        model = robot.model
        data = model.createData() if data is None else data
        com = pin.centerOfMass(model, data, q)
        feet = robot.foot_positions(q, data)
        feet[:, 2] -= self.foot_radius_m
        return feet - com

    # -- dynamics --
    def dynamics(self, x: np.ndarray, f: np.ndarray, r: np.ndarray) -> np.ndarray:
        """x' of the nonlinear model at state ``x``, forces ``f`` (n_feet * nc) and contact points
        ``r`` (n_feet x 3, relative to the CoM, world)."""
        out = self._functions[0](np.asarray(x, float), np.ravel(f).astype(float), np.ravel(r).astype(float))
        return np.asarray(out).ravel()

    def accelerations(self, x: np.ndarray, f: np.ndarray, r: np.ndarray) -> np.ndarray:
        """[CoM acceleration; angular acceleration] (world, 3 + 3; m/s^2, rad/s^2) at ``x`` with ``f``."""
        xdot = self.dynamics(x, f, r)
        out = np.zeros(6)
        out[list(self.axes.translation)] = xdot[self.velocity]
        out[[3 + a for a in self.axes.rotation]] = xdot[self.angular_velocity]
        return out

    def linearise(self, x: np.ndarray, f: np.ndarray, r: np.ndarray) -> Linearisation:
        """The Jacobians of the dynamics at each of N points: ``x`` (N, nx), ``f`` (N, n_feet * nc),
        ``r`` (N, n_feet, 3); ``c = x'(x, f) - A x - B f``. One call of the generated function."""
        x = np.atleast_2d(np.asarray(x, float))
        return self._evaluator(x.shape[0])(x, f, r)

    def linearise_discrete(self, x: np.ndarray, f: np.ndarray, r: np.ndarray, dt_s: float) -> DiscreteDynamics:
        """``discretise(linearise(x, f, r), dt_s)`` in one call of a generated function (the same
        Taylor series by Horner's rule at the fixed :data:`ZOH_SQUARINGS` and :data:`ZOH_TERMS`);
        where a point's ``|A dt|_1`` exceeds :data:`ZOH_MAX_NORM` (the series would lose accuracy),
        the readable path. The two agree to rounding (tests/test_mpc.py)."""
        x = np.atleast_2d(np.asarray(x, float))
        dyn, norm = self._evaluator(x.shape[0], float(dt_s))(x, f, r)
        if norm > ZOH_MAX_NORM:
            return self.discretise(self.linearise(x, f, r), dt_s)
        return dyn

    def discretise(self, lin: Linearisation, dt_s: float, order: int = 12) -> DiscreteDynamics:
        """Zero-order hold of ``lin`` over ``dt_s``: the exact discretisation of the linear model, the
        top rows of ``expm([[A B c], [0 0 0]] dt)`` = ``[Phi, Psi [B c]]`` with ``Phi = expm(A dt)``
        and ``Psi = sum_k A^k dt^(k+1) / (k+1)!``, by their Taylor series (at most ``order`` terms,
        as many as the bound ``|A h|^k / k!`` of a term's entries takes to fall below 1e-16, summed
        by Horner's rule with ``Phi = I + A Psi``) after scaling the step so that ``|A h|_1 <= 0.5``,
        then squared back (``Phi' = Phi Phi``, ``Psi' = Phi Psi + Psi``)."""
        A, B, c = lin.A, lin.B, lin.c
        n, nx = A.shape[0], A.shape[1]
        norm = float(np.max(np.abs(A).sum(axis=1))) * dt_s if n else 0.0
        squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
        h = dt_s / 2.0**squarings
        Ah = A * h
        # the terms fall as |A h|^k / k! (|A h| <= 0.5 after scaling): as many as it takes below 1e-16
        bound = norm / 2.0**squarings
        terms, size = 1, bound
        while terms < order and size >= 1e-16:
            terms += 1
            size *= bound / terms
        Phi, Psi = zoh_series(Ah, h, terms, squarings, np.eye(nx), np.matmul)
        Bd = np.matmul(Psi, B)
        cd = np.matmul(Psi, c[:, :, None])[:, :, 0]
        return DiscreteDynamics(Phi, Bd, cd, float(dt_s))

    # -- the symbolic model --
    @functools.cached_property
    def _functions(self):
        """(dynamics, linearisation) as CasADi functions of (x, f, r)."""
        import casadi as ca

        nt, nr, nf = self.n_translation, self.n_rotation, self.n_feet
        x = ca.SX.sym("x", self.nx)
        f = ca.SX.sym("f", nf * nt)
        r = ca.SX.sym("r", nf * 3)
        St = np.eye(3)[list(self.axes.translation)]
        Sr = np.eye(3)[list(self.axes.rotation)]
        euler = ca.mtimes(Sr.T, x[self.attitude])
        omega = ca.mtimes(Sr.T, x[self.angular_velocity])
        R = ca.vertcat(*[ca.horzcat(*row) for row in _rotation_zyx(euler, ca)])
        Iw = ca.mtimes([R, ca.DM(self.inertia_kg_m2), R.T])
        total = ca.SX.zeros(3)
        torque = ca.SX.zeros(3)
        for i in range(nf):
            fi = ca.mtimes(St.T, f[nt * i : nt * (i + 1)])
            total += fi
            torque += ca.cross(r[3 * i : 3 * i + 3], fi)
        gravity = np.array([0.0, 0.0, -self.gravity_m_s2])
        vdot = ca.mtimes(St, total / self.mass_kg + gravity)
        rhs = ca.mtimes(Sr, torque - ca.cross(omega, ca.mtimes(Iw, omega)))
        wdot = ca.solve(ca.mtimes([Sr, Iw, Sr.T]), rhs) if nr > 1 else rhs / ca.mtimes([Sr, Iw, Sr.T])
        cp, sp = ca.cos(euler[1]), ca.sin(euler[1])
        cy, sy = ca.cos(euler[2]), ca.sin(euler[2])
        # E^-1 for Z-Y-X angles: omega_world = E(Theta) Theta'
        Einv = ca.vertcat(
            ca.horzcat(cy / cp, sy / cp, 0),
            ca.horzcat(-sy, cy, 0),
            ca.horzcat(cy * sp / cp, sy * sp / cp, 1),
        )
        edot = ca.mtimes(Sr, ca.mtimes(Einv, omega))
        xdot = ca.vertcat(x[self.velocity], edot, vdot, wdot)
        dyn = ca.Function("srb_dynamics", [x, f, r], [xdot])
        A = ca.jacobian(xdot, x)
        B = ca.jacobian(xdot, f)
        c = xdot - ca.mtimes(A, x) - ca.mtimes(B, f)
        lin = ca.Function("srb_linearise", [x, f, r], [ca.densify(A), ca.densify(B), c], {"cse": True})
        return dyn, lin

    @functools.lru_cache(maxsize=8)  # noqa: B019 - a few horizon lengths per model, living as long as it
    def _evaluator(self, n: int, dt_s: float | None = None) -> _Linearise:
        return _Linearise(self, n, dt_s)

    def _discrete_function(self, dt_s: float):
        """The generated single-point ``(x, f, r) -> [vec(A_d^T), vec(B_d^T), c_d, |A dt|_1]``."""
        import casadi as ca

        lin = self._functions[1]
        args = [ca.SX.sym(name, lin.size1_in(i)) for i, name in enumerate(("x", "f", "r"))]
        A, B, c = lin(*args)
        h = dt_s / 2.0**ZOH_SQUARINGS
        Ah = A * h
        Phi, Psi = zoh_series(Ah, h, ZOH_TERMS, ZOH_SQUARINGS, ca.SX.eye(self.nx), ca.mtimes)
        rows = ca.sum2(ca.fabs(A)) * dt_s
        norm = rows[0]
        for i in range(1, self.nx):
            norm = ca.fmax(norm, rows[i])
        out = ca.vertcat(ca.vec(ca.densify(Phi).T), ca.vec(ca.densify(ca.mtimes(Psi, B)).T), ca.mtimes(Psi, c), norm)
        return ca.Function(DISCRETE_FUNCTION_NAME, args, [out], {"cse": True})

    @functools.cached_property
    def fingerprint(self) -> str:
        """What the generated linearisation depends on (its cache key)."""
        import hashlib

        from wbc.compiled_terms import host_isa, source_digest

        h = hashlib.sha256()
        h.update(source_digest(sys.modules[__name__]))
        h.update(host_isa().encode())
        numbers = (self.mass_kg, self.inertia_kg_m2.tolist(), self.axes, self.n_feet, self.gravity_m_s2)
        h.update(repr(numbers).encode())
        return h.hexdigest()[:24]


class _Linearise:
    """The linearisation of one model at ``n`` points (``dt_s`` None), or its zero-order hold over
    ``dt_s`` with the largest ``|A dt|_1``: the generated single-point function (compiled C from the
    cache, or CasADi's virtual machine) mapped over the points, called through fixed buffers."""

    def __init__(self, model: RigidBodyModel, n: int, dt_s: float | None = None) -> None:
        from wbc.compiled_terms import cached_function

        self.model, self.n, self.dt_s = model, n, dt_s
        nx, nu = model.nx, model.n_feet * model.nc
        self.shapes = (nx, nu)

        def build():
            import casadi as ca

            lin = model._functions[1]
            args = [ca.SX.sym(name, lin.size1_in(i)) for i, name in enumerate(("x", "f", "r"))]
            A, B, c = lin(*args)
            return ca.Function(FUNCTION_NAME, args, [ca.vertcat(ca.vec(A.T), ca.vec(B.T), c)], {"cse": True})

        compiled = model.backend == "compiled"
        if dt_s is None:
            one = cached_function(model.fingerprint, "mpc", FUNCTION_NAME, build, compiled)
        else:
            key = f"{model.fingerprint}-zoh-{dt_s!r}"
            one = cached_function(key, "mpc", DISCRETE_FUNCTION_NAME, lambda: model._discrete_function(dt_s), compiled)
        fn = one.map(n)
        self._x = np.zeros((n, nx))
        self._f = np.zeros((n, nu))
        self._r = np.zeros((n, 3 * model.n_feet))
        self._out = np.zeros((n, nx * nx + nx * nu + nx + (dt_s is not None)))
        self._buffer, self._eval = fn.buffer()
        for i, arr in enumerate((self._x, self._f, self._r)):
            self._buffer.set_arg(i, memoryview(arr))
        self._buffer.set_res(0, memoryview(self._out))
        #: the dynamics of the last call (what :attr:`_out` holds)
        self.last = None

    def holds(self, dyn) -> bool:
        """Whether :attr:`_out` still holds ``dyn`` (the last call's: the steps' rows of ``A``, ``B``
        and ``c``, :meth:`rows`)."""
        return self.last is dyn

    def rows(self) -> tuple[int, int, int, int, int, int]:
        """The addresses of step 0's ``A``, ``B``, ``c`` in :attr:`_out` and their strides from step to
        step (doubles), for ``condense.c`` to read them where the generated call wrote them."""
        nx, nu = self.shapes
        at, row = self._out.ctypes.data, self._out.shape[1]
        return at, at + 8 * nx * nx, at + 8 * nx * (nx + nu), row, row, row

    def __call__(self, x: np.ndarray, f: np.ndarray, r: np.ndarray) -> Linearisation:
        n, (nx, nu) = self.n, self.shapes
        self._x[:] = x
        self._f[:] = np.reshape(f, (n, nu))
        self._r[:] = np.reshape(r, (n, -1))
        self._eval()
        out = self._out
        A = out[:, : nx * nx].reshape(n, nx, nx).copy()
        B = out[:, nx * nx : nx * (nx + nu)].reshape(n, nx, nu).copy()
        c = out[:, nx * (nx + nu) : nx * (nx + nu + 1)].copy()
        if self.dt_s is None:
            return Linearisation(A, B, c)
        dyn = self.last = DiscreteDynamics(A, B, c, self.dt_s, self)
        return dyn, float(out[:, -1].max())
