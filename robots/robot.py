"""The loaded robot: Pinocchio model, MuJoCo model, feet, actuation, conventions."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robots.actuation import ActuatorLimits
from robots.conventions import StateMap
from robots.description import RobotDescription
from robots.roots import Root


@dataclass
class Robot:
    """One robot with one root mode (``planar``: trunk on rails x, z, pitch; ``free``: floating base).

    ``root`` is the root's name (what files and messages carry), :attr:`root_kind` its
    :mod:`robots.roots` object. ``model``/``data`` are Pinocchio's, ``mj_model`` MuJoCo's (scene with
    floor). Everything that crosses between the two goes through ``state_map`` (:mod:`robots.conventions`).
    """

    description: RobotDescription
    root: str
    model: object
    mj_model: object
    state_map: StateMap
    actuation: object
    q_standing: np.ndarray
    data: object = field(repr=False, default=None)

    # -- identity --
    def digest(self) -> bytes:
        """What the files derived from this robot depend on (the cache keys of its compiled libraries and
        of its fitted templates): the Pinocchio model, the root, trunk, feet and hips, the actuation (kind,
        structure and limits), the standing pose and the leg rest length."""
        import hashlib

        h = hashlib.sha256()
        h.update(self.model.saveToString().encode())
        h.update(repr((self.root, tuple(self.feet), self.trunk_frame, tuple(self.hip_frames))).encode())
        act = self.actuation
        h.update(repr((str(act.kind), act.signature(), sorted(act.limits.as_dict().items()))).encode())
        h.update(np.asarray(self.q_standing, dtype=float).tobytes())
        h.update(repr(float(self.leg_rest_length_m)).encode())
        return h.digest()

    @property
    def name(self) -> str:
        return self.description.name

    @property
    def root_kind(self) -> Root:
        """The root (:class:`~robots.roots.PlanarRoot` or :class:`~robots.roots.FreeRoot`)."""
        return self.state_map.root

    @property
    def feet(self) -> tuple[str, ...]:
        return self.description.feet

    @property
    def hip_frames(self) -> tuple[str, ...]:
        return self.description.hips

    @property
    def trunk_frame(self) -> str:
        return self.description.trunk

    @property
    def leg_rest_length_m(self) -> float:
        return self.description.leg_rest_length_m

    @property
    def foot_radius_m(self) -> float:
        return self.description.foot_radius_m

    @property
    def friction(self) -> float:
        return self.description.friction

    @property
    def mass_kg(self) -> float:
        import pinocchio as pin

        return float(pin.computeTotalMass(self.model))

    @property
    def leg_mass_fraction(self) -> float:
        """One leg's share of the robot's mass: the bodies the joints below the root carry, over the
        legs, over the total (the pantograph 0.02, solo12 0.13)."""
        model, nr = self.model, self.state_map.n_root_v
        legs = sum(model.inertias[j].mass for j in range(1, model.njoints) if model.joints[j].idx_v >= nr)
        return float(legs) / len(self.feet) / self.mass_kg

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    # -- actuation --
    @property
    def actuator_names(self) -> tuple[str, ...]:
        return self.actuation.names

    @property
    def nu(self) -> int:
        return len(self.actuation.names)

    @property
    def limits(self) -> ActuatorLimits:
        return self.actuation.limits

    def update_kinematics(self, q: np.ndarray, data=None):
        """Joint Jacobians and frame placements at q (what the actuation and feet need)."""
        import pinocchio as pin

        data = self.data if data is None else data
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        return data

    def actuation_matrix(self, q: np.ndarray, data=None) -> np.ndarray:
        """B(q) with tau = B u (nv x nu). Pass ``data`` already updated at q to skip kinematics."""
        if data is None:
            data = self.update_kinematics(q)
        return self.actuation.matrix(self.model, data, q)

    def actuator_rates(self, q: np.ndarray, v: np.ndarray, data=None) -> np.ndarray:
        """Rod speeds (m/s) or joint speeds (rad/s) of the actuators."""
        if data is None:
            data = self.update_kinematics(q)
        return self.actuation.rates(self.model, data, v)

    def force_bounds(self, q: np.ndarray, v: np.ndarray, data=None) -> tuple[np.ndarray, np.ndarray]:
        """Actuator force bounds at the state (force-velocity envelope for cylinders)."""
        if data is None:
            data = self.update_kinematics(q)
        return self.actuation.force_bounds(self.model, data, v)

    # -- frames (typed: a URDF may give a link and a joint one name) --
    @property
    def trunk_frame_id(self) -> int:
        """Pinocchio frame id of the trunk (its link)."""
        import pinocchio as pin

        return self.model.getFrameId(self.trunk_frame, pin.FrameType.BODY)

    @property
    def foot_frame_ids(self) -> tuple[int, ...]:
        """Pinocchio frame ids of the foot-sphere centres (body frames), order FL, FR, HL, HR."""
        import pinocchio as pin

        return tuple(self.model.getFrameId(f, pin.FrameType.BODY) for f in self.feet)

    @property
    def hip_frame_ids(self) -> tuple[int, ...]:
        """Pinocchio frame ids of the hips (joint frames), order FL, FR, HL, HR."""
        import pinocchio as pin

        return tuple(self.model.getFrameId(h, pin.FrameType.JOINT) for h in self.hip_frames)

    # -- feet --
    def foot_positions(self, q: np.ndarray, data=None) -> np.ndarray:
        """World positions of the foot-sphere centres (4 x 3), order FL, FR, HL, HR."""
        import pinocchio as pin

        data = self.data if data is None else data
        pin.framesForwardKinematics(self.model, data, q)
        return np.array([data.oMf[self.model.getFrameId(f, pin.FrameType.BODY)].translation for f in self.feet])

    def feet_inverse_kinematics(self, q: np.ndarray, targets: np.ndarray, iterations: int = 30) -> np.ndarray:
        """Joint coordinates putting the feet at ``targets`` (feet x 3, world), the root of ``q``
        fixed: damped least squares on the feet's world-aligned Jacobians, within the joint limits."""
        import pinocchio as pin

        model, data = self.model, self.model.createData()
        nrq, nrv = self.state_map.n_root_q, self.state_map.n_root_v
        frames = [model.getFrameId(f, pin.FrameType.BODY) for f in self.feet]
        lo, hi = model.lowerPositionLimit[nrq:], model.upperPositionLimit[nrq:]
        q = q.copy()
        for _ in range(iterations):
            self.update_kinematics(q, data)
            err = np.concatenate([targets[i] - data.oMf[fid].translation for i, fid in enumerate(frames)])
            if np.max(np.abs(err)) < 1e-9:
                break
            lwa = pin.LOCAL_WORLD_ALIGNED
            jac = np.vstack([pin.getFrameJacobian(model, data, fid, lwa)[:3, nrv:] for fid in frames])
            dq = np.zeros(model.nv)
            dq[nrv:] = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(len(err)), err)
            q = pin.integrate(model, q, dq)
            q[nrq:] = np.clip(q[nrq:], lo, hi)
        return q

    def foot_joint_mask(self) -> np.ndarray:
        """(feet, joints) bool: joint j (velocity index below the root) moves foot i, from the
        structurally non-zero columns of the foot Jacobians at the standing pose."""
        import pinocchio as pin

        data = self.model.createData()
        self.update_kinematics(self.q_standing, data)
        nr = self.state_map.n_root_v
        rows = []
        for fid in self.foot_frame_ids:
            J = pin.getFrameJacobian(self.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, nr:]
            rows.append(np.abs(J).max(axis=0) > 1e-12)
        return np.array(rows)

    def plant_spec(self):
        """A fresh, editable ``mujoco.MjSpec`` of this robot's scene (what ``mj_model`` was compiled
        from); ``robots.loader.compile_spec(spec, robot.description)`` compiles it."""
        from robots.loader import mj_spec_for

        return mj_spec_for(self.description, self.root, self.actuation)

    # -- conventions --
    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.state_map.to_mujoco(q, v)

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.state_map.from_mujoco(qpos, qvel)

    def summary(self) -> dict:
        return {
            "name": self.name,
            "root": self.root,
            "mass_kg": round(self.mass_kg, 3),
            "nq": self.nq,
            "nv": self.nv,
            "actuators": len(self.actuator_names),
            "actuation": str(self.actuation.kind),
            "description": self.description.summary,
        }
