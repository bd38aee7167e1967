"""The actuators' limits as per-foot force bounds: ``lower <= M_i f_i + offset_i <= upper``.

A stance foot's ground force ``f_i`` (world, N) loads its leg's joints with ``-J_i^T f_i`` (``J_i``
the foot's world-aligned Jacobian on the leg's joints), which the leg's actuators hold with
``B_i u_i`` (``B_i``: the rows of the actuation matrix ``B(q)`` for the leg's joints and its
actuators' columns; square for both robots: two cylinders per pantograph leg, three motors per
solo12 leg). From the leg's joint rows of the dynamics, ``M a + h = B u + sum J^T f``, at zero
acceleration:

    u_i = M_i f_i + offset_i,   M_i = -B_i^-1 J_i^T,   offset_i = B_i^-1 h_i(q, v)

``h_i`` the leg's bias forces (its own weight, Coriolis). The bounds are the actuators' own at the
state: for cylinders the force-velocity envelope at the current rod speeds
(``robot.force_bounds(q, v)``), for motors their torque limits.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots.robot import Robot


@dataclass(frozen=True)
class LegForceMap:
    """Per foot: actuator efforts as an affine map of the foot's ground force, and their bounds.

    Arrays over feet (robot order), ``n_per_leg`` actuators per leg, efforts in the actuators' units
    (N for cylinders, N m for motors)."""

    #: (n_feet, n_per_leg, 3): effort per newton of world-frame foot force
    matrix: np.ndarray
    #: (n_feet, n_per_leg): the effort at zero foot force (the leg's bias forces)
    offset: np.ndarray
    #: (n_feet, n_per_leg): effort bounds at the state
    lower: np.ndarray
    upper: np.ndarray
    #: (n_feet, n_per_leg): the actuators' indices in ``robot.actuator_names``
    actuators: np.ndarray

    @property
    def n_per_leg(self) -> int:
        return self.matrix.shape[1]

    @classmethod
    def from_terms(cls, terms) -> LegForceMap:
        """The map from a controller's tick terms (:class:`wbc.compiled_terms.CompiledTickTerms` at
        the state: ``J_feet``, ``B``, ``h``, ``force_lo``/``force_hi``), the legs' structure cached
        per robot: what :meth:`at_state` computes, without a second pass of Pinocchio."""
        joints, acts = _leg_structure(terms.robot)
        bound = _compiled_call(terms, joints, acts)
        if bound is not None:  # actuators.c: the same arithmetic in one call
            call, args, matrix, offset = bound
            status = call(*args)
            if status:
                raise np.linalg.LinAlgError(f"the leg of foot {status - 1}: singular actuation matrix")
            return cls(matrix.copy(), offset.copy(), terms.force_lo[acts], terms.force_hi[acts], acts)
        return cls.from_terms_readable(terms)

    @classmethod
    def from_terms_readable(cls, terms) -> LegForceMap:
        """:meth:`from_terms` by numpy (batched ``np.linalg.solve``): the reference of the compiled call."""
        joints, acts = _leg_structure(terms.robot)
        J = terms.J_feet  # (feet, 3, nv)
        at_b, at_j = _flat_indices(joints, acts, terms.B.shape, J.shape)
        Bi = terms.B.take(at_b)  # (feet, joints, actuators): square, checked once per robot
        rhs = np.empty((*joints.shape, 4))  # (feet, joints, 4): the leg's Jacobian columns and bias
        rhs[:, :, :3] = J.take(at_j)
        rhs[:, :, 3] = terms.h.take(joints)
        sol = np.linalg.solve(Bi, rhs)
        return cls(-sol[:, :, :3], sol[:, :, 3], terms.force_lo[acts], terms.force_hi[acts], acts)

    @classmethod
    def at_state(
        cls,
        robot: Robot,
        q: np.ndarray,
        v: np.ndarray | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> LegForceMap:
        """The map at ``(q, v)`` (``v`` None: at rest, no bias velocity terms) with the actuators'
        bounds at that state (``bounds`` overrides them, e.g. ``robot.actuation.bounds_at_rates``
        with another supply pressure)."""
        import pinocchio as pin

        from wbc import WbcError

        model = robot.model
        data = model.createData()
        v = np.zeros(robot.nv) if v is None else np.asarray(v, dtype=float)
        h = pin.nonLinearEffects(model, data, q, v).copy()
        robot.update_kinematics(q, data)
        B = robot.actuation_matrix(q, data)
        lower, upper = robot.force_bounds(q, v, data) if bounds is None else bounds
        nrv = robot.state_map.n_root_v
        mask = robot.foot_joint_mask()
        mats, offsets, los, his, acts = [], [], [], [], []
        for i, foot in enumerate(robot.feet):
            joints = nrv + np.flatnonzero(mask[i])
            used = np.flatnonzero(np.abs(B[joints]).max(axis=0) > 1e-12)
            Bi = B[np.ix_(joints, used)]
            if Bi.shape[0] != Bi.shape[1] or np.linalg.matrix_rank(Bi) < Bi.shape[0]:
                raise WbcError(
                    f"{robot.name}: the leg of {foot} has {len(joints)} joints and {len(used)} actuators "
                    f"(rank {np.linalg.matrix_rank(Bi)}); the MPC's actuator rows need one actuator per joint"
                )
            J = pin.getFrameJacobian(model, data, robot.foot_frame_ids[i], pin.LOCAL_WORLD_ALIGNED)[:3, joints]
            mats.append(-np.linalg.solve(Bi, J.T))
            offsets.append(np.linalg.solve(Bi, h[joints]))
            los.append(np.asarray(lower)[used])
            his.append(np.asarray(upper)[used])
            acts.append(used)
        sizes = {len(a) for a in acts}
        if len(sizes) != 1:
            raise WbcError(f"{robot.name}: legs with different numbers of actuators ({sorted(sizes)})")
        return cls(np.array(mats), np.array(offsets), np.array(los), np.array(his), np.array(acts))


_STRUCTURES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _leg_structure(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(n_feet, n_per_leg) each: the velocity indices of each leg's joints and the actuators that
    drive them (checked once per robot: one actuator per joint, the same number on every leg)."""
    key = id(robot)
    if key not in _STRUCTURES:
        probe = LegForceMap.at_state(robot, robot.q_standing)  # raises if the legs do not fit
        nrv = robot.state_map.n_root_v
        mask = robot.foot_joint_mask()
        joints = np.array([nrv + np.flatnonzero(mask[i]) for i in range(len(robot.feet))])
        _STRUCTURES[key] = (joints, np.asarray(probe.actuators))
    return _STRUCTURES[key]


_FLAT: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _flat_indices(
    joints: np.ndarray, acts: np.ndarray, b_shape: tuple, j_shape: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of each leg's (joint, actuator) entries in ``B`` (nv, nu) and of its (joint,
    component) entries in the feet's Jacobians (feet, 3, nv): ``np.take`` of them gives the leg's
    ``B[joints][:, acts]`` and ``J[:, joints].T`` of every foot at once (once per shape)."""
    key = (id(joints), id(acts), b_shape, j_shape)  # the arrays of _leg_structure, kept per robot
    hit = _FLAT.get(key)
    if hit is None:
        nu, nv = b_shape[1], j_shape[2]
        at_b = joints[:, :, None] * nu + acts[:, None, :]
        feet = np.arange(joints.shape[0])[:, None, None]
        at_j = feet * (3 * nv) + np.arange(3)[None, None, :] * nv + joints[:, :, None]
        hit = _FLAT[key] = (at_b, at_j)
    return hit


SOURCE = Path(__file__).with_name("actuators.c")
_LIB: list = []  # the loaded library (or None), once per process
_BOUND: dict[int, tuple] = {}


def _declare_leg_maps(lib) -> None:
    i, p, n = ctypes.c_int, ctypes.c_void_p, ctypes.c_long
    lib.mpc_leg_maps.argtypes = [i, i, i, n, n] + [p] * 8
    lib.mpc_leg_maps.restype = i


def _library():
    """The compiled ``actuators.c`` (:func:`wbc.mpc.condensed.compiled_library`, cached like the
    condensing's), once per process; None when that is not possible (the numpy path is used)."""
    if not _LIB:
        from wbc.mpc.condensed import compiled_library

        _LIB.append(compiled_library(SOURCE, "the MPC's compiled leg maps", _declare_leg_maps))
    return _LIB[0]


def _compiled_call(terms, joints: np.ndarray, acts: np.ndarray):
    """(function, arguments, matrix, offset) of ``actuators.c`` bound to ``terms``' arrays (kept per
    terms object while they are the same arrays: the tick terms' fixed views), or None (no library,
    or arrays not laid out for it)."""
    B, J, h = terms.B, terms.J_feet, terms.h
    key = id(terms)
    hit = _BOUND.get(key)
    if hit is not None and hit[0] is terms and hit[1] is B and hit[2] is J and hit[3] is h:
        return hit[4]
    lib = _library()
    ok = (
        lib is not None
        and all(a.dtype == np.float64 for a in (B, J, h))
        and J.flags.c_contiguous
        and h.flags.c_contiguous
        and joints.dtype == np.int64
        and acts.dtype == np.int64
    )
    bound = keep = None
    if ok:
        nf, nj = joints.shape
        joints, acts = np.ascontiguousarray(joints), np.ascontiguousarray(acts)
        matrix, offset = np.zeros((nf, nj, 3)), np.zeros((nf, nj))
        work = np.zeros(nj * (nj + 4))
        strides = [s // 8 for s in B.strides]
        keep = (joints, acts, matrix, offset, work)
        args = [nf, nj, J.shape[2], *strides] + [a.ctypes.data for a in (joints, acts, B, J, h, matrix, offset, work)]
        bound = (lib.mpc_leg_maps, args, matrix, offset)
    if len(_BOUND) > 16:
        _BOUND.clear()
    _BOUND[key] = (terms, B, J, h, bound, keep)  # keep: the arrays the addresses point into
    return bound
