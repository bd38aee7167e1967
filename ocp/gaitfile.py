"""Gait files (``cursorial.gait/1``): one periodic stride as an ``.npz`` without pickled objects.

Contents:

* ``meta`` -- JSON text: ``schema``, ``robot``, ``root``, ``gait``, ``speed_m_s``, ``period_s``,
  ``stride_length_m``, ``feet``, ``actuators``, ``integrator``, ``solver`` (status, iterations, wall
  time), ``reference`` (source of the template stride: ``template`` or ``impulse``) and
  ``reference_note`` (one line: which template, fitted how, or why the impulse reference),
  ``schedule`` (the contact schedule the OCP solved: ``{"touchdown": [...], "duty": [...]}``,
  fractions of the stride per foot in ``feet`` order, :meth:`ocp.schedule.ContactSchedule.to_meta`;
  its stance table on the N intervals is ``contact``). Files written before ``schedule`` existed
  are read with the schedule of their ``contact`` table (:attr:`Gait.schedule`). Written by the OCP
  since the energy objective, and optional on reading: ``period`` (``mode`` fixed or free,
  ``reference_period_s``, a free period's ``bounds_s``), ``cost`` (``objective``, ``total``, ``terms``:
  each term's share of the optimum) and ``energy`` (:func:`ocp.energy.stride_energy`: positive
  actuator work per stride and cost of transport);
* a transition between two gaits (:mod:`ocp.transition`) is a gait file of its own kind: ``kind``
  ``"transition"`` (absent: ``"periodic"``), ``gait`` ``"A->B"``, ``transition`` (``from`` and ``to``:
  the two gaits' file, gait, speed, period; ``strides``: per stride its nodes, schedule and blend
  weight, :class:`ocp.schedule.StrideSequence`, whose stance table is ``contact``) and no
  ``schedule``; ``period_s`` is its duration, ``stride_length_m`` the distance it covers and
  ``speed_m_s`` their ratio; node 0 is the first gait's node 0, node N the second's up to x;
* arrays ``t`` (N+1) s, ``q`` (N+1, nq), ``v`` (N+1, nv), ``a`` (N, nv), ``u`` (N, nu),
  ``f`` (N, feet, 3) world-frame contact forces on the feet (zero in swing), ``contact`` (N, feet) bool.

At every node ``rnea(q_k, v_k, a_k) = B(q_k) u_k + sum_i J_i(q_k)^T f_k,i`` (Pinocchio conventions;
``J_i`` the foot's translational Jacobian in world-aligned axes), and ``v_{k+1} = v_k + dt a_k``,
``q_{k+1} = integrate(q_k, dt v_{k+1})`` (meta ``integrator`` ``semi_implicit_euler``) or
``integrate(q_k, dt (v_k + v_{k+1}) / 2)`` (``trapezoidal``). Node N is node 0 shifted by one stride along x.

``speed_m_s`` is >= 0: a gait in place (0 m/s) is a gait; a solver's |mean speed| up to
:data:`SPEED_TOLERANCE_M_S` (e.g. -9.6e-13 m/s) is written and read as 0.

* :func:`save` validates as :func:`load` does, then writes atomically (temporary file in the same
  directory, then rename); :func:`check_output_path` tells before a long solve whether it can;
* :func:`load` validates (schema, readable members, shapes, finiteness; with a robot its name,
  root, sizes and joint limits; optionally the gait kind) and raises :class:`GaitFileError`;
* :func:`check` is an independent numerical check with Pinocchio (no CasADi) of a gait on a robot.
"""

from __future__ import annotations

import json
import math
import os
import struct
import zipfile
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ocp import OcpError
from ocp.schedule import ContactSchedule, StrideSequence
from robots.files import atomic_write_npz, check_output_file

SCHEMA = "cursorial.gait/1"
META_KEYS = (
    "schema",
    "robot",
    "root",
    "gait",
    "speed_m_s",
    "period_s",
    "stride_length_m",
    "feet",
    "actuators",
    "integrator",
    "solver",
)
ARRAYS = ("t", "q", "v", "a", "u", "f", "contact")
#: what a gait file holds (``meta["kind"]``; absent: periodic)
KINDS = ("periodic", "transition")
SUFFIX = ".npz"
#: |mean speed| (m/s) at or below which a gait is in place: written and read as 0 m/s
SPEED_TOLERANCE_M_S = 1e-6
#: how far (rad, or m for a prismatic joint) a joint may lie outside the model's position limits in
#: a loaded gait (the independent check's ``joint_position`` tolerance)
JOINT_LIMIT_TOLERANCE = 1e-6
#: what reading a damaged or truncated ``.npz`` raises (``np.load`` decompresses members lazily)
_READ_ERRORS = (
    OSError,
    ValueError,
    EOFError,
    KeyError,
    zipfile.BadZipFile,
    zlib.error,
    struct.error,
    NotImplementedError,  # a compression method zipfile does not support
    RuntimeError,  # an encrypted member
)


class GaitFileError(OcpError):
    """A gait file that cannot be used (the message names the file and what is wrong)."""


@dataclass(frozen=True)
class Gait:
    """One stride (see the module docstring). ``meta`` is the decoded JSON."""

    meta: dict
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    f: np.ndarray
    contact: np.ndarray

    @property
    def n_nodes(self) -> int:
        """Number of intervals N (nodes 0..N)."""
        return self.a.shape[0]

    @property
    def period_s(self) -> float:
        return float(self.meta["period_s"])

    @property
    def dt(self) -> float:
        return self.period_s / self.n_nodes

    @property
    def speed_m_s(self) -> float:
        return float(self.meta["speed_m_s"])

    @property
    def stride_length_m(self) -> float:
        return float(self.meta["stride_length_m"])

    @property
    def feet(self) -> tuple[str, ...]:
        return tuple(self.meta["feet"])

    @property
    def kind(self) -> str:
        """``"periodic"`` (one stride, repeated) or ``"transition"`` (played once, :mod:`ocp.transition`)."""
        return str(self.meta.get("kind", "periodic"))

    @property
    def strides(self) -> StrideSequence:
        """The contact schedule as a sequence of strides: a transition's own, a periodic gait's one stride."""
        name = str(self.meta.get("gait", "gait"))
        if self.kind == "transition":
            return StrideSequence.from_meta(name, self.meta["transition"]["strides"])
        return StrideSequence(name, (self.schedule,), (self.n_nodes,))

    @property
    def schedule(self) -> ContactSchedule:
        """The contact schedule of ``meta["schedule"]``; for a file without one (written before it
        existed), the schedule of the ``contact`` table (one stance per foot per stride). A transition
        has none (:attr:`strides`)."""
        name = str(self.meta.get("gait", "gait"))
        if self.kind == "transition":
            raise GaitFileError(f"the {name} transition has no periodic schedule; its strides are Gait.strides")
        if "schedule" in self.meta:
            return ContactSchedule.from_meta(name, self.meta["schedule"])
        return ContactSchedule.from_stance_table(name, self.contact)

    def phase(self, k: int | np.ndarray) -> np.ndarray | float:
        """Stride phase in [0, 1) of node ``k``."""
        return (np.asarray(k) / self.n_nodes) % 1.0

    def leg_progress(self, k: int) -> np.ndarray:
        """Per foot, the elapsed fraction in [0, 1) of its current stance or swing at node ``k``
        (intervals counted cyclically over the stride; ``contact[k]`` says which of the two)."""
        n = self.n_nodes
        out = np.zeros(len(self.feet))
        for i in range(len(self.feet)):
            col = self.contact[:, i]
            if col.all() or not col.any():
                out[i] = (k % n) / n
                continue
            start = k
            while col[(start - 1) % n] == col[k % n]:
                start -= 1
            end = k
            while col[(end + 1) % n] == col[k % n]:
                end += 1
            out[i] = (k - start) / (end - start + 1)
        return out

    def node(self, k: int) -> dict:
        """Everything at node ``k`` (0..N-1): ``t, phase, q, v, a, u, f, contact, leg_progress``."""
        if not 0 <= k < self.n_nodes:
            raise GaitFileError(f"node {k} out of range; valid: 0..{self.n_nodes - 1}")
        return {
            "t": float(self.t[k]),
            "phase": float(self.phase(k)),
            "q": self.q[k],
            "v": self.v[k],
            "a": self.a[k],
            "u": self.u[k],
            "f": self.f[k],
            "contact": self.contact[k],
            "leg_progress": self.leg_progress(k),
        }

    def shifted(self, nodes: int) -> Gait:
        """The same periodic stride started ``nodes`` nodes later: node k of the result is node
        ``k + nodes`` (cyclic; q carried by whole strides along x so that it stays continuous and
        starts at this gait's x), the schedule's touch-downs ``nodes / N`` earlier. Every node keeps
        its dynamics (each node's q, v, a, u, f together), so :func:`check` holds as it did."""
        if self.kind == "transition":
            raise GaitFileError(
                f"the {self.meta.get('gait', 'gait')} transition is played once: it has no phase to shift"
            )
        n = self.n_nodes
        s = int(nodes) % n
        if s == 0:
            return self
        k = np.arange(n + 1) + s
        wraps = k // n
        q = self.q[k % n].copy()
        q[:, 0] += wraps * self.stride_length_m - (self.q[s, 0] - self.q[0, 0])
        v = self.v[k % n].copy()
        roll = (np.arange(n) + s) % n
        meta = json.loads(json.dumps(self.meta))
        sched = self.schedule
        shifted = ContactSchedule(sched.name, tuple((td - s / n) % 1.0 for td in sched.touchdown), sched.duty)
        meta["schedule"] = shifted.to_meta()
        return Gait(
            meta,
            self.t.copy(),
            q,
            v,
            self.a[roll].copy(),
            self.u[roll].copy(),
            self.f[roll].copy(),
            self.contact[roll].copy(),
        )

    def at_time(self, time_s: float) -> dict:
        """The node in force at ``time_s`` (periodic; q shifted by whole strides along x)."""
        strides = math.floor(time_s / self.period_s)
        k = min(int((time_s - strides * self.period_s) / self.dt), self.n_nodes - 1)
        out = self.node(k)
        q = out["q"].copy()
        q[0] += strides * self.stride_length_m
        out["q"] = q
        return out


def from_solution(solution, reference_source: str | None = None) -> Gait:
    """A :class:`Gait` from an :class:`ocp.problem.GaitSolution`."""
    p = solution.problem
    arr = solution.arrays()
    robot = p.robot
    timing = p.timing(solution.x)
    meta = {
        "schema": SCHEMA,
        "robot": robot.name,
        "root": robot.root,
        "gait": p.reference.gait,
        "speed_m_s": float(p.speed_m_s),
        "period_s": float(timing["period_s"]),
        "stride_length_m": float(timing["stride_length_m"]),
        "feet": list(robot.feet),
        "actuators": list(robot.actuator_names),
        "actuation": str(robot.actuation.kind),
        "integrator": p.options.integrator,
        "limit_margin": float(p.options.limit_margin),
        "shared_pairs": [[p.feet[i], p.feet[j]] for i, j in p.shared_pairs],
        "force_rise_s": p.options.force_rise_s,
        "skim_time_s": p.options.skim_time_s,
        "ground_force_rise_s": p.options.ground_force_rise_s,
        "stroke_margin": p.options.stroke_margin,
        "trunk_height_band_m": p.options.trunk_height_band_m,
        "joint_acceleration_bound_rad_s2": p.options.joint_acceleration_bound_rad_s2,
        "touchdown_descent_m_s": None
        if p.options.touchdown_descent_m_s is None
        else list(p.options.touchdown_descent_m_s),
        "foot_force_bound_mg": p.options.foot_force_bound_mg,
        "schedule_nodes": p.options.schedule_nodes,
        "solver": solution.solver_meta(),
        "reference": reference_source or p.reference.source,
        "reference_note": p.reference.description,
        **({"schedule": p.schedule.to_meta()} if p.schedule is not None else {}),
        "nodes": int(p.N),
        "friction": float(p.mu),
        "foot_radius_m": float(p.foot_radius),
    }
    lo, hi = p.options.period_bounds
    meta["period"] = {
        "mode": p.options.period,
        "reference_period_s": float(p.period_s),
        **({"bounds_s": [lo * p.period_s, hi * p.period_s]} if p.free_period else {}),
    }
    meta["cost"] = {
        "objective": p.options.objective,
        "total": float(solution.objective),
        "terms": p.cost_breakdown(solution.x),
        "weights": asdict(p.options.weights),
    }
    f = arr["f"].copy()
    f[~p.contact] = 0.0
    gait = Gait(_snap_in_place(meta), timing["t"], arr["q"], arr["v"], arr["a"], arr["u"], f, p.contact.copy())
    from ocp.energy import stride_energy

    gait.meta["energy"] = stride_energy(gait, robot)
    return gait


def check_output_path(path: str | os.PathLike) -> Path:
    """Whether :func:`save` can write ``path``, checked before any work and creating nothing: it
    ends in ``.npz``, is not a folder, and its folder is writable or can be created
    (:func:`robots.files.check_output_file`). Raises :class:`GaitFileError`."""
    return check_output_file(path, what="gait file", suffix=SUFFIX, error=GaitFileError)


def save(gait: Gait, path: str | os.PathLike) -> Path:
    """Write ``gait`` to ``path`` atomically (``.npz``, no pickles); returns the path.

    The gait is validated first as :func:`load` validates it (what this writes, ``load`` reads),
    and a |speed| <= :data:`SPEED_TOLERANCE_M_S` is written as 0. Missing parent folders are
    created, and removed again if the write fails. Any failure raises :class:`GaitFileError` and
    leaves nothing behind."""
    path = check_output_path(path)
    arrays = {name: np.asarray(getattr(gait, name)) for name in ARRAYS}
    arrays["contact"] = arrays["contact"].astype(bool)
    meta = _checked_meta(path, gait.meta, arrays, writing=True)
    try:
        atomic_write_npz(
            path, {"meta": np.array(json.dumps(meta, sort_keys=True)), **arrays}, compressed=False, parents=True
        )
    except OSError as exc:
        raise GaitFileError(f"cannot write gait file {str(path)!r}: {exc.strerror or exc}") from None
    return path


def load(path: str | os.PathLike, robot=None, gait: str | None = None) -> Gait:
    """Read and validate a gait file; every problem raises :class:`GaitFileError` naming the file.

    With ``robot``, also check it is that robot's (name, root, sizes, feet, actuators) and that
    every joint stays within the model's position limits (to :data:`JOINT_LIMIT_TOLERANCE`); with
    ``gait`` (e.g. ``"bound"``), that the file holds that gait."""
    path = Path(path)
    if not path.is_file():
        raise GaitFileError(f"{path}: no such gait file")
    try:
        # np.load is lazy: a member is decompressed, and its CRC checked, when it is accessed, so
        # every member is read here, inside the guard
        with np.load(path, allow_pickle=False) as data:
            contents = {k: np.asarray(data[k]) for k in data.files}
    except _READ_ERRORS as exc:
        kind = (
            type(exc).__name__ if type(exc).__module__ == "builtins" else f"{type(exc).__module__}.{type(exc).__name__}"
        )
        reason = " ".join(f"{kind}: {exc}".split())
        raise GaitFileError(f"{path}: not a readable .npz gait file, damaged or truncated ({reason})") from None
    if "meta" not in contents:
        raise GaitFileError(f"{path}: missing array 'meta'; a gait file holds meta, {', '.join(ARRAYS)}")
    try:
        meta = json.loads(str(contents["meta"]))
    except json.JSONDecodeError as exc:
        raise GaitFileError(f"{path}: meta is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise GaitFileError(f"{path}: meta must be a JSON object")
    for name in ARRAYS:
        if name not in contents:
            raise GaitFileError(f"{path}: missing array {name!r}; a gait file holds meta, {', '.join(ARRAYS)}")
    arrays = {k: contents[k] for k in ARRAYS}
    meta = _checked_meta(path, meta, arrays)
    loaded = Gait(
        meta=meta, **{k: (arrays[k].astype(bool) if k == "contact" else arrays[k].astype(float)) for k in ARRAYS}
    )
    if gait is not None and meta["gait"] != gait:
        raise GaitFileError(f"gait file {path} holds a {meta['gait']}, not a {gait}")
    if robot is not None:
        _check_robot(path, loaded, robot)
    return loaded


def _checked_meta(path: Path, meta: dict, arrays: dict, writing: bool = False) -> dict:
    """A copy of ``meta``, validated with ``arrays`` (:func:`_validate`), with a |speed| within
    :data:`SPEED_TOLERANCE_M_S` (and its stride length) set to 0."""
    try:
        if not isinstance(meta, dict):
            raise GaitFileError(f"{path}: meta must be a dict, got {type(meta).__name__}")
        if meta.get("schema") != SCHEMA:
            raise GaitFileError(f"{path}: schema {meta.get('schema')!r} is not supported; valid choices: {SCHEMA}")
        missing = [k for k in META_KEYS if k not in meta]
        if missing:
            raise GaitFileError(f"{path}: meta lacks {', '.join(missing)}")
        _validate(path, meta, arrays)
    except GaitFileError as exc:
        if writing:
            raise GaitFileError(f"not writing an invalid gait: {exc}") from None
        raise
    return _snap_in_place(meta)


def _snap_in_place(meta: dict) -> dict:
    """A copy of ``meta`` with a |speed| <= :data:`SPEED_TOLERANCE_M_S` (and its stride) set to 0."""
    meta = dict(meta)
    if abs(meta["speed_m_s"]) <= SPEED_TOLERANCE_M_S:
        meta["speed_m_s"] = 0.0
    if abs(meta["stride_length_m"]) <= SPEED_TOLERANCE_M_S * meta["period_s"]:
        meta["stride_length_m"] = 0.0
    return meta


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _validate(path: Path, meta: dict, arr: dict) -> None:
    period = meta["period_s"]
    if not (_number(period) and period > 0):
        raise GaitFileError(f"{path}: meta period_s must be a positive number of seconds, got {period!r}")
    tol = SPEED_TOLERANCE_M_S
    speed, stride = meta["speed_m_s"], meta["stride_length_m"]
    if not (_number(speed) and speed >= -tol):
        raise GaitFileError(f"{path}: meta speed_m_s must be a number >= 0 m/s (0 in place, to {tol:g}), got {speed!r}")
    if not (_number(stride) and stride >= -tol * period):
        raise GaitFileError(
            f"{path}: meta stride_length_m must be a number >= 0 m (0 in place, to {tol:g} m/s x period_s), "
            f"got {stride!r}"
        )
    if not (isinstance(meta["gait"], str) and meta["gait"]):
        raise GaitFileError(f"{path}: meta gait must name the gait (e.g. 'bound'), got {meta['gait']!r}")
    feet, actuators = meta["feet"], meta["actuators"]
    if not (isinstance(feet, list) and feet and isinstance(actuators, list) and actuators):
        raise GaitFileError(f"{path}: meta feet and actuators must be non-empty lists")
    if arr["q"].ndim != 2 or arr["q"].shape[0] < 2:
        raise GaitFileError(f"{path}: q must have shape (N+1, nq), got {arr['q'].shape}")
    n1, nq = arr["q"].shape
    n = n1 - 1
    nv = arr["v"].shape[1] if arr["v"].ndim == 2 else -1
    expected = {
        "t": (n + 1,),
        "v": (n + 1, nv),
        "a": (n, nv),
        "u": (n, len(actuators)),
        "f": (n, len(feet), 3),
        "contact": (n, len(feet)),
    }
    for name, shape in expected.items():
        if arr[name].shape != shape or nv < 1:
            raise GaitFileError(f"{path}: array {name!r} has shape {arr[name].shape}, expected {shape}")
    if arr["contact"].dtype != bool:
        raise GaitFileError(f"{path}: contact must be bool, got {arr['contact'].dtype}")
    for name in ARRAYS[:-1]:
        if not np.issubdtype(arr[name].dtype, np.number):
            raise GaitFileError(f"{path}: array {name!r} must be numeric, got {arr[name].dtype}")
        if not np.all(np.isfinite(arr[name])):
            raise GaitFileError(f"{path}: array {name!r} contains NaN or infinite values")
    if np.any(arr["f"][~arr["contact"]] != 0.0):
        raise GaitFileError(f"{path}: swing feet (contact false) carry non-zero forces")
    dt = meta["period_s"] / n
    if np.max(np.abs(arr["t"] - dt * np.arange(n + 1))) > 1e-9 * max(1.0, meta["period_s"]):
        raise GaitFileError(f"{path}: t is not the uniform grid 0..period_s with N = {n} intervals")
    kind = meta.get("kind", "periodic")
    if kind not in KINDS:
        raise GaitFileError(f"{path}: meta kind {kind!r} is not supported; valid choices: {', '.join(KINDS)}")
    if kind == "transition":
        info = meta.get("transition")
        try:
            if not isinstance(info, dict) or not all(k in info for k in ("from", "to", "strides")):
                raise OcpError(f"transition must be an object with from, to and strides, got {info!r}")
            strides = StrideSequence.from_meta(str(meta["gait"]), info["strides"])
        except OcpError as exc:
            raise GaitFileError(f"{path}: meta {exc}") from None
        if strides.n_feet != len(feet) or strides.n_nodes != n:
            raise GaitFileError(
                f"{path}: meta transition strides list {strides.n_feet} feet and {strides.n_nodes} intervals, "
                f"the gait has {len(feet)} and {n}"
            )
        if not np.array_equal(strides.stance_table(), arr["contact"]):
            raise GaitFileError(f"{path}: contact is not the stance table of the transition's strides")
    if "schedule" in meta:
        try:
            schedule = ContactSchedule.from_meta(str(meta["gait"]), meta["schedule"])
        except OcpError as exc:
            raise GaitFileError(f"{path}: meta {exc}") from None
        if schedule.n_feet != len(feet):
            raise GaitFileError(f"{path}: meta schedule lists {schedule.n_feet} feet, the gait has {len(feet)}")
        if not np.array_equal(schedule.stance_table(n), arr["contact"]):
            raise GaitFileError(f"{path}: contact is not the stance table of the meta schedule on its {n} intervals")


def _check_robot(path: Path, gait: Gait, robot) -> None:
    if gait.meta["robot"] != robot.name:
        raise GaitFileError(f"{path}: gait of robot {gait.meta['robot']!r}, not of {robot.name!r}")
    if gait.meta["root"] != robot.root:
        raise GaitFileError(f"{path}: gait with a {gait.meta['root']!r} root, the robot has a {robot.root!r} root")
    if gait.q.shape[1] != robot.nq or gait.v.shape[1] != robot.nv:
        raise GaitFileError(
            f"{path}: q/v sizes ({gait.q.shape[1]}, {gait.v.shape[1]}) differ from the robot's ({robot.nq}, {robot.nv})"
        )
    if tuple(gait.meta["feet"]) != tuple(robot.feet) or tuple(gait.meta["actuators"]) != tuple(robot.actuator_names):
        raise GaitFileError(f"{path}: feet or actuators differ from robot {robot.name!r}")
    _check_joint_limits(path, gait, robot)


def _check_joint_limits(path: Path, gait: Gait, robot) -> None:
    """The joint (past the root) and node furthest outside the model's position limits, if any is
    more than :data:`JOINT_LIMIT_TOLERANCE` outside."""
    model = robot.model
    nr = robot.state_map.n_root_q
    lo, hi = model.lowerPositionLimit[nr:], model.upperPositionLimit[nr:]
    qj = gait.q[:, nr:]
    excess = np.maximum(lo - qj, 0.0) + np.maximum(qj - hi, 0.0)
    if not excess.size or excess.max() <= JOINT_LIMIT_TOLERANCE:
        return
    k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
    iq = nr + int(i)
    joint = next(
        j for j in range(1, model.njoints) if model.joints[j].idx_q <= iq < model.joints[j].idx_q + model.joints[j].nq
    )
    name = model.names[joint]
    unit = " rad" if model.joints[joint].shortname().startswith("JointModelR") else ""
    count = int((excess > JOINT_LIMIT_TOLERANCE).sum())
    raise GaitFileError(
        f"{path}: joint {name} at node {int(k)} is {qj[k, i]:.6g}{unit}, outside {robot.name}'s limits "
        f"[{lo[i]:.6g}, {hi[i]:.6g}]{unit} by {excess[k, i]:.3g} (tolerance {JOINT_LIMIT_TOLERANCE:g}; "
        f"{count} joint value{'s' if count > 1 else ''} outside in all)"
    )


# ---------------------------------------------------------------------------------------------- check
def check(gait: Gait, robot, boundary: tuple[Gait, Gait] | None = None) -> dict[str, float]:
    """Independent residuals of ``gait`` on ``robot`` with Pinocchio (no CasADi). All in SI units:

    ``dynamics_rel`` (max |rnea - B u - sum J^T f| / max |rnea|), ``integrator_v``, ``integrator_q``,
    ``periodic_q``, ``periodic_v`` (after removing the stride shift; for a transition, with
    ``boundary`` its two gaits ``(A, B)``, instead ``initial_q``, ``initial_v``: node 0 against A's
    node 0, and ``final_q``, ``final_v``: node N against B's node 0 moved to node N's x),
    ``mean_speed_error_m_s``, ``vertical_impulse_ratio`` (the ground's vertical impulse over the
    gait, sum f_z dt, over m g T), ``vertical_momentum_change_ratio`` (m (vz_N - vz_0) of the CoM over
    m g T: 0 for a periodic gait, a few percent for a transition whose end states move the CoM
    vertically at different speeds) and ``vertical_impulse``, the impulse balance
    ``|impulse ratio - momentum change ratio - 1|`` (for a periodic gait: the impulse per stride against
    m g T),
    ``friction`` (max of sqrt(fx^2 + fy^2) - mu fz), ``unilateral`` (max of -fz), ``stance_height``
    (max |z - r|), ``ground_penetration`` (max of r - z over every foot and node: a foot's sphere
    below the ground), ``stance_slip`` (xy motion of a stance foot per interval), ``force_bounds``,
    ``stroke``, ``rod_speed``, ``force_velocity`` (violations of ``robot.force_bounds``),
    ``joint_position``, ``joint_velocity`` (violations of the model's limits).
    """
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    n, dt = gait.n_nodes, gait.dt
    # the configuration step's velocity: v_k+1 (semi-implicit Euler), or the interval's mean (trapezoidal)
    mean = gait.meta.get("integrator") == "trapezoidal"
    frames = [model.getFrameId(x, pin.FrameType.BODY) for x in robot.feet]
    mu = float(robot.friction)
    r = float(robot.foot_radius_m)
    out: dict[str, float] = {}
    dyn, tau_max = 0.0, 0.0
    ivel, ipos = 0.0, 0.0
    fb = stroke = rods = fv = 0.0
    lim = robot.limits
    step = 0.5 * (gait.v[:n] + gait.v[1 : n + 1]) if mean else gait.v[1 : n + 1]
    for k in range(n):
        q, v, a, u, f = gait.q[k], gait.v[k], gait.a[k], gait.u[k], gait.f[k]
        tau = pin.rnea(model, data, q, v, a).copy()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        rhs = robot.actuation_matrix(q, data) @ u
        for i, fid in enumerate(frames):
            rhs += pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3].T @ f[i]
        dyn = max(dyn, float(np.abs(tau - rhs).max()))
        tau_max = max(tau_max, float(np.abs(tau).max()))
        ivel = max(ivel, float(np.abs(gait.v[k + 1] - v - dt * a).max()))
        ipos = max(
            ipos,
            float(np.abs(pin.difference(model, pin.integrate(model, q, dt * step[k]), gait.q[k + 1])).max()),
        )
        fb = max(fb, float(np.max(np.maximum(lim.force_min - u, 0.0) + np.maximum(u - lim.force_max, 0.0))))
        lo, hi = robot.force_bounds(q, v, data)
        fv = max(fv, float(np.max(np.maximum(lo - u, 0.0) + np.maximum(u - hi, 0.0))))
        if robot.actuation.has_strokes:
            sd = robot.actuator_rates(q, v, data)
            rods = max(rods, float(np.max(np.abs(sd) - lim.rod_speed_max_m_s)))
            pin.framesForwardKinematics(model, data, q)
            s = robot.actuation.strokes(data)
            stroke = max(
                stroke, float(np.max(np.maximum(lim.stroke_min_m - s, 0.0) + np.maximum(s - lim.stroke_max_m, 0.0)))
            )
    out["dynamics_abs"] = dyn
    out["max_generalised_force"] = tau_max
    out["dynamics_rel"] = dyn / max(tau_max, 1e-12)
    out["integrator_v"] = ivel
    out["integrator_q"] = ipos
    if gait.kind == "transition":
        if boundary is None:
            raise GaitFileError("checking a transition needs its two gaits (boundary=(A, B))")
        first, second = boundary
        start = first.q[0].copy()
        start[0] = gait.q[0, 0]
        end = second.q[0].copy()
        end[0] = gait.q[n, 0]
        out["initial_q"] = float(np.abs(pin.difference(model, start, gait.q[0])).max())
        out["initial_v"] = float(np.abs(gait.v[0] - first.v[0]).max())
        out["final_q"] = float(np.abs(pin.difference(model, end, gait.q[n])).max())
        out["final_v"] = float(np.abs(gait.v[n] - second.v[0]).max())
    else:
        shifted = gait.q[0].copy()
        shifted[0] += gait.stride_length_m
        out["periodic_q"] = float(np.abs(pin.difference(model, shifted, gait.q[n])).max())
        out["periodic_v"] = float(np.abs(gait.v[n] - gait.v[0]).max())
    weight = float(robot.mass_kg * np.linalg.norm(model.gravity.linear))
    out["vertical_impulse_ratio"] = float(gait.f[:, :, 2].sum() * dt / (weight * gait.period_s))
    vz = []
    for k in (0, n):  # the CoM's vertical velocity at the two ends
        pin.centerOfMass(model, data, gait.q[k], gait.v[k])
        vz.append(float(data.vcom[0][2]))
    out["vertical_momentum_change_ratio"] = float(robot.mass_kg * (vz[1] - vz[0]) / (weight * gait.period_s))
    out["vertical_impulse"] = abs(out["vertical_impulse_ratio"] - out["vertical_momentum_change_ratio"] - 1.0)
    out["mean_speed_error_m_s"] = abs((gait.q[n, 0] - gait.q[0, 0]) / gait.period_s - gait.speed_m_s)
    fz = gait.f[:, :, 2]
    tangential = np.linalg.norm(gait.f[:, :, :2], axis=2)
    stance = gait.contact
    out["friction"] = float(np.max(np.where(stance, tangential - mu * fz, 0.0), initial=0.0))
    out["unilateral"] = float(np.max(np.where(stance, -fz, 0.0), initial=0.0))
    out["swing_force"] = float(np.abs(gait.f[~stance]).max(initial=0.0))
    height = slip = below = 0.0
    for k in range(n):
        p0 = robot.foot_positions(gait.q[k], data)
        p1 = robot.foot_positions(gait.q[k + 1], data)
        below = max(below, float(np.max(r - p0[:, 2])))
        for i in range(len(frames)):
            if stance[k, i]:
                height = max(height, abs(p0[i, 2] - r), abs(p1[i, 2] - r))
                slip = max(slip, float(np.linalg.norm(p1[i, :2] - p0[i, :2])))
    out["stance_height"] = height
    out["ground_penetration"] = max(below, 0.0)
    out["stance_slip"] = slip
    out["force_bounds"] = fb
    out["force_velocity"] = fv
    out["stroke"] = stroke
    out["rod_speed"] = max(rods, 0.0)
    nr = robot.state_map.n_root_q
    qlo, qhi = model.lowerPositionLimit[nr:], model.upperPositionLimit[nr:]
    qj = gait.q[:, nr:]
    out["joint_position"] = float(np.max(np.maximum(qlo - qj, 0.0) + np.maximum(qj - qhi, 0.0)))
    nrv = robot.state_map.n_root_v
    vlim = model.velocityLimit[nrv:]
    out["joint_velocity"] = float(np.max(np.maximum(np.abs(gait.v[:, nrv:]) - vlim, 0.0)))
    return out


#: tolerances of :func:`passes` (SI units; ``dynamics_rel`` relative to the largest generalised force)
TOLERANCES = {
    "dynamics_rel": 1e-6,
    "integrator_v": 1e-6,
    "integrator_q": 1e-6,
    "periodic_q": 1e-6,
    "periodic_v": 1e-6,
    "initial_q": 1e-6,
    "initial_v": 1e-6,
    "final_q": 1e-6,
    "final_v": 1e-6,
    "mean_speed_error_m_s": 1e-6,
    "vertical_impulse": 0.02,
    "friction": 1e-6,
    "unilateral": 1e-6,
    "swing_force": 0.0,
    "stance_height": 1e-6,
    "ground_penetration": 1e-6,
    "stance_slip": 1e-6,
    "force_bounds": 1e-6,
    "force_velocity": 1e-3,
    "stroke": 1e-6,
    "rod_speed": 1e-6,
    "joint_position": 1e-6,
    "joint_velocity": 1e-6,
}


def failures(residuals: dict[str, float]) -> dict[str, float]:
    """The residuals of :func:`check` above :data:`TOLERANCES` (empty when the gait passes)."""
    return {k: v for k, v in residuals.items() if k in TOLERANCES and not v <= TOLERANCES[k]}
