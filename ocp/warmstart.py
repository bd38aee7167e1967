"""Initial guesses for :class:`ocp.problem.PeriodicGaitProblem` (all return a scaled decision vector).

* :func:`template_guess` -- trunk path and forces from the reference stride; stance feet under the hip
  at mid-stance, swing feet on a smooth arc to the next foothold; joints by damped least-squares
  inverse kinematics (Pinocchio); the swing legs' joints then re-planned for the least joint
  acceleration (the OCP's dominant cost term) above the clearance (:func:`min_acceleration_swings`);
  velocities and accelerations by differences along the integrator
  (so the integrator, stance and periodicity constraints hold exactly); actuator commands and stance
  forces per node by a small QP on the dynamics inside the friction pyramid and the actuator limits
  (strictly inside, by a margin).
* :func:`naive_guess` -- the standing pose at every node, zero velocities, forces and commands.
* :func:`neighbour_guess` -- a solved gait (another speed) resampled by stride phase, its x stretched
  to the new stride; velocities, accelerations and commands recomputed as in the template guess.
"""

from __future__ import annotations

import numpy as np

from ocp import OcpError


def _root_pose(problem, x: float, z: float, pitch: float, q_like: np.ndarray) -> np.ndarray:
    q = q_like.copy()
    problem.robot.root_kind.set_sagittal_pose(q, x, z, pitch)
    return q


def _foot_targets(problem) -> np.ndarray:
    """(N+1, feet, 3) world foot targets from the reference body path and the stance table: stance
    feet under their hip at mid-stance, swing feet on a smoothstep / sin^2 arc that reaches the next
    foothold one node before touch-down."""
    import pinocchio as pin

    robot, n, contact = problem.robot, problem.N, problem.contact
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_standing)
    trunk = data.oMf[robot.model.getFrameId(robot.trunk_frame, pin.FrameType.BODY)]
    stand = robot.foot_positions(robot.q_standing)
    hip_off = np.array([(trunk.inverse() * data.oMf[h]).translation for h in robot.hip_frame_ids])
    t = problem.t
    body_nodes, _ = problem.reference.sample(t)
    out = np.zeros((n + 1, problem.nf, 3))
    r = problem.foot_radius
    height = problem.clearance_m * 1.5
    for i in range(problem.nf):
        col = contact[:, i]
        out[:, i, 1] = stand[i, 1]
        if not col.any():
            out[:, i, 0] = body_nodes[:, 0] + hip_off[i, 0]
            out[:, i, 2] = stand[i, 2]
            continue
        # stance runs [ka, kb] over intervals -> nodes ka..kb+1, foothold under the hip at mid-stance
        runs = _runs(col)
        holds = []
        for ka, length in runs:
            mid_t = (ka + 0.5 * length) * problem.dt
            body_mid, _ = problem.reference.sample(np.array([mid_t]))
            th = body_mid[0, 2]
            holds.append((ka, length, body_mid[0, 0] + hip_off[i, 0] * np.cos(th)))
        for idx, (ka, length, xh) in enumerate(holds):
            for j in range(length + 1):
                node = ka + j
                for rep in (-1, 0, 1):
                    m = node + rep * n
                    if 0 <= m <= n:
                        out[m, i, 0] = xh + rep * problem.stride_length_m
                        out[m, i, 2] = r
            # swing from the end of this stance to the next one
            kb_node = ka + length
            nxt = holds[(idx + 1) % len(holds)]
            nxt_node = nxt[0] + (n if (idx + 1) >= len(holds) else 0)
            nxt_x = nxt[2] + (problem.stride_length_m if (idx + 1) >= len(holds) else 0.0)
            span = nxt_node - kb_node
            for j in range(1, span):
                s = min(j / max(span - 1, 1), 1.0)  # at the foothold one node early: soft touchdown
                blend = 3 * s * s - 2 * s**3
                for rep in (-1, 0, 1):
                    m = kb_node + j + rep * n
                    if 0 <= m <= n:
                        out[m, i, 0] = xh + blend * (nxt_x - xh) + rep * problem.stride_length_m
                        out[m, i, 2] = r + height * np.sin(np.pi * s) ** 2
    return out


def _runs(col: np.ndarray) -> list[tuple[int, int]]:
    """Cyclic runs of True in ``col`` as (start, length), starts in [0, n)."""
    n = len(col)
    if col.all():
        return [(0, n)]
    start = int(np.argmin(col))  # a False
    runs, k = [], 0
    while k < n:
        idx = (start + k) % n
        if col[idx]:
            length = 0
            while length < n and col[(idx + length) % n]:
                length += 1
            runs.append((idx, length))
            k += length
        else:
            k += 1
    return sorted(runs)


def complete_guess(problem, q: np.ndarray, forces: np.ndarray, margin: float = 0.02) -> np.ndarray:
    """Scaled vector from configurations ``q`` (N+1, nq) and forces (N, feet, 3): velocities and
    accelerations along the integrator, then per node a small QP (:func:`_node_commands`) for the
    commands and the stance forces on the dynamics."""
    import pinocchio as pin

    robot, n, dt = problem.robot, problem.N, problem.dt
    model = robot.model
    v = np.zeros((n + 1, problem.nv))
    for k in range(n):
        v[k + 1] = pin.difference(model, q[k], q[k + 1]) / dt
    v[0] = v[n] if problem.boundary is None else problem.boundary.v_initial
    a = (v[1:] - v[:-1]) / dt
    f_ref = np.where(problem.contact[:, :, None], forces, 0.0)
    if not problem.lateral_forces:
        f_ref[:, :, 1] = 0.0
    u = np.zeros((n, problem.nu))
    f = np.zeros_like(f_ref)
    limits = _CommandLimits(problem)
    data = model.createData()
    for k in range(n):
        u[k], f[k] = _node_commands(problem, limits, data, q[k], v[k], a[k], f_ref[k], problem.contact[k], margin)
    return problem.pack(q, v, u, f)


class _CommandLimits:
    """The actuator constraints that are affine in the commands at a given state: force bounds and
    the actuation kind's path constraints (the force-velocity envelope of cylinders), ``lo <= g0 + G u <= hi``."""

    def __init__(self, problem) -> None:
        import casadi as ca

        q, v, u = ca.SX.sym("q", problem.nq), ca.SX.sym("v", problem.nv), ca.SX.sym("u", problem.nu)
        rows = [p for p in problem.act.path_constraints(q, v, u) if ca.depends_on(p.expr, u)]
        self.lower_u, self.upper_u = problem.act.force_bounds()
        self.function = None
        if rows:
            g = ca.vertcat(*[p.expr for p in rows])
            self.lower = np.concatenate([p.lower for p in rows])
            self.upper = np.concatenate([p.upper for p in rows])
            self.function = ca.Function(
                "affine", [q, v], [ca.substitute(g, u, ca.DM.zeros(problem.nu)), ca.jacobian(g, u)]
            )

    def rows(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(G, lo - g0, hi - g0)`` at the state (empty when the kind has no such constraint)."""
        if self.function is None:
            return np.zeros((0, len(self.lower_u))), np.zeros(0), np.zeros(0)
        g0, jac = (np.array(x) for x in self.function(q, v))
        g0 = g0.ravel()
        return jac, self.lower - g0, self.upper - g0


def _node_commands(problem, limits, data, q, v, a, f_ref, stance, margin):
    """Commands ``u`` and forces ``f`` (feet x 3) of one node: the least-squares dynamics residual
    ``rnea - B u - sum J^T f`` (in m g) plus a pull of the forces to the reference (weight 0.1: where two
    feet share a stance the residual hardly depends on how they split the load, and a weaker pull let
    the QP pile it on one foot; measured on the planar gallops at 1, 3, 5 m/s, IPOPT 20, 17, 15 -> 14,
    13, 13 iterations from the template start with the pull at 1e-4 -> 0.1, the bounds within one;
    both before the predictor-corrector of :data:`ocp.problem.solve.PRIMAL_WARM_START_OPTIONS`),
    subject to the friction pyramid, the actuator force bounds and the affine path constraints, all shrunk by
    ``margin`` so the guess is strictly inside them (ProxSuite, dense: a few tens of unknowns)."""
    import pinocchio as pin
    import proxsuite

    robot, model = problem.robot, problem.robot.model
    nu = problem.nu
    mg = problem.mass_kg * problem.gravity
    u_scale = np.maximum(np.abs(limits.lower_u), np.abs(limits.upper_u))
    comps = [0, 1, 2] if problem.lateral_forces else [0, 2]
    mu = problem.mu / np.sqrt(2.0) if problem.lateral_forces else problem.mu
    tau = pin.rnea(model, data, q, v, a).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    cols, idx = [robot.actuation_matrix(q, data) * u_scale / mg], []
    for i, fid in enumerate(robot.foot_frame_ids):
        if stance[i]:
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            cols.append(jac[comps].T)
            idx.extend((i, c) for c in comps)
    # unknowns z = [u / u_scale, f_stance / (m g)]; residual M z - tau / (m g)
    M = np.hstack(cols)
    nz = M.shape[1]
    force_weight = 0.1
    weights = np.concatenate([np.full(nu, 1e-8), np.full(nz - nu, force_weight)])
    z_ref = np.concatenate([np.zeros(nu), [f_ref[i, c] / mg for i, c in idx]])
    hessian = M.T @ M + np.diag(weights)
    gradient = -M.T @ (tau / mg) - weights * z_ref
    eye = np.eye(nz)
    G, lo_g, hi_g = limits.rows(q, v)
    C = [eye[:nu], (G * u_scale) @ eye[:nu]]
    lo = [limits.lower_u / u_scale * (1 - margin), lo_g + margin]
    hi = [limits.upper_u / u_scale * (1 - margin), hi_g - margin]
    feet_cols: dict[int, dict[int, int]] = {}
    for j, (i, c) in enumerate(idx):
        feet_cols.setdefault(i, {})[c] = nu + j
    for cmap in feet_cols.values():
        for c in comps[:-1]:
            for sign in (1.0, -1.0):  # mu (1 - margin) f_z -+ f_c >= 0
                row = np.zeros(nz)
                row[cmap[2]], row[cmap[c]] = mu * (1 - margin), -sign
                C.append(row[None])
                lo.append(np.zeros(1))
                hi.append(np.full(1, np.inf))
    big = 1e20
    lo_all = np.clip(np.concatenate(lo), -big, big)
    hi_all = np.clip(np.concatenate(hi), -big, big)
    res = proxsuite.proxqp.dense.solve(hessian, gradient, None, None, np.vstack(C), lo_all, hi_all, eps_abs=1e-10)
    z = np.asarray(res.x)
    if res.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.isfinite(z).all():
        # no command meets every limit at this state (e.g. a rod faster than its envelope allows):
        # the unconstrained least squares, clipped to the force bounds, with non-negative f_z
        z = np.linalg.solve(hessian, -gradient)
        z[:nu] = np.clip(z[:nu], limits.lower_u / u_scale, limits.upper_u / u_scale)
        for cmap in feet_cols.values():
            z[cmap[2]] = max(z[cmap[2]], 0.0)
    f = np.zeros((problem.nf, 3))
    for j, (i, c) in enumerate(idx):
        f[i, c] = z[nu + j] * mg
    return z[:nu] * u_scale, f


def template_guess(problem, margin: float = 0.02) -> np.ndarray:
    """Initial guess from the reference stride (module docstring)."""
    q = min_acceleration_swings(problem, _arc_configurations(problem))
    return complete_guess(problem, q, problem.ref_force, margin)


def _arc_configurations(problem) -> np.ndarray:
    """(N+1, nq): the trunk on the reference and the feet on :func:`_foot_targets` (stance feet on
    their footholds, swing feet on the foot-space arcs), by inverse kinematics."""
    import pinocchio as pin

    robot, n = problem.robot, problem.N
    body, _ = problem.reference.sample(problem.t)
    feet = _foot_targets(problem)
    q = np.zeros((n + 1, problem.nq))
    prev = robot.q_standing.copy()
    # The reference is the trunk's x, z, pitch (what the cost tracks) of a rigid body whose centre of
    # mass moves under the reference forces. Put the robot's centre of mass where that body's is: on
    # the reference less the trunk-to-CoM offset of the standing pose, so the trunk is on the
    # reference on average and the CoM accelerations are the reference's.
    data = robot.model.createData()
    trunk0 = np.asarray(problem.trunk_pose(robot.q_standing)).ravel()
    com0 = pin.centerOfMass(robot.model, data, robot.q_standing)
    offset = np.array([trunk0[0] - com0[0], trunk0[1] - com0[2]])
    for k in range(n + 1):
        target = body[k, :2] - offset
        x, z = body[k, 0], body[k, 1]
        for _ in range(3):
            qk = _root_pose(problem, x, z, body[k, 2], prev)
            qk = robot.feet_inverse_kinematics(qk, feet[k])
            com = pin.centerOfMass(robot.model, data, qk)
            x, z = x + target[0] - com[0], z + target[1] - com[2]
        prev = qk
        q[k] = qk
    q[n] = q[0]
    q[n, 0] = q[0, 0] + problem.stride_length_m
    q[:, 0] -= q[0, 0]  # x_0 = 0 is a bound of the problem: meet it here, not by clipping one node
    return q


def min_acceleration_swings(problem, q: np.ndarray, clearance_margin: float = 0.1, rounds: int = 3) -> np.ndarray:
    """``q`` (N+1, nq) with every swing leg's joints re-planned for the least joint acceleration.

    Per foot, the joints that move it are free at the swing nodes and fixed (as given) at the
    grounded nodes and, with ``soft_touchdown``, at the node before touch-down (the foot already on
    its foothold, so the touch-down velocity is small). They minimise the sum over the stride of the
    squared cyclic second differences ``q_k+1 - 2 q_k + q_k-1`` -- ``dt^2`` times the accelerations
    the integrator gives (:func:`complete_guess`), so the OCP's joint-acceleration term up to its
    weight -- subject to the OCP's ``foot_height`` lower bound raised by the fraction
    ``clearance_margin`` (linearised about the current legs, ``rounds`` times, starting from the
    foot-space arcs of :func:`_arc_configurations`) and the joint limits; a leg whose QP fails keeps
    its last iterate. The root (placed for the arcs' centre of mass, not re-placed) and the stance
    legs are untouched; the joints stay periodic.

    Measured on the planar pantograph bound at 3 m/s: the guess's objective 1.63 -> 1.08 (the
    optimum's 0.954, of which the joint-acceleration term is 0.914), IPOPT 12 -> 11 iterations from
    it (with the model sheet's cylinders; with the 2.5 m/s rods and +-0.14 m strokes it takes 12,
    the naive start 18)."""
    import pinocchio as pin
    import proxsuite

    robot, n = problem.robot, problem.N
    model = robot.model
    nrq, nrv = problem.n_root_q, robot.state_map.n_root_v
    if problem.nq - nrq != problem.nv - nrv:  # joints with more coordinates than speeds: not planned here
        return q
    q = q.copy()
    data = model.createData()
    height_lo = _node_lower_bounds(problem, "foot_height")  # (N, feet): foot z - radius >= this
    second = _cyclic_second_difference(n)
    joint_mask = robot.foot_joint_mask()
    for i, foot in enumerate(robot.feet):
        col = problem.contact[:, i]
        if col.all() or not col.any():
            continue
        fixed = col | np.roll(col, 1)  # grounded nodes: stance over interval k or k-1
        if problem.options.soft_touchdown:
            fixed |= np.roll(col & ~np.roll(col, 1), -1)  # the node before a touch-down
        free, held = np.flatnonzero(~fixed), np.flatnonzero(fixed)
        joints = nrq + np.flatnonzero(joint_mask[i])
        speeds = nrv + np.flatnonzero(joint_mask[i])
        nj, m = len(joints), len(free)
        # unknowns node-major, x[a * nj + j] = joint j at free node a; cost |D_free x + D_held q_held|^2
        d_free, d_held = second[:, free], second[:, held]
        hessian = np.kron(d_free.T @ d_free, np.eye(nj))
        gradient = (d_free.T @ (d_held @ q[held][:, joints])).ravel()
        lo_q = np.tile(np.clip(model.lowerPositionLimit[joints], -1e20, 1e20), m)
        hi_q = np.tile(np.clip(model.upperPositionLimit[joints], -1e20, 1e20), m)
        frame = model.getFrameId(foot, pin.FrameType.BODY)
        x = q[free][:, joints].ravel()
        for _ in range(rounds):
            rows, lower = np.zeros((m, m * nj)), np.zeros(m)
            for a, k in enumerate(free):
                qk = q[k].copy()
                qk[joints] = x[a * nj : (a + 1) * nj]
                pin.computeJointJacobians(model, data, qk)
                pin.updateFramePlacements(model, data)
                jz = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[2, speeds]
                rows[a, a * nj : (a + 1) * nj] = jz
                floor = max(height_lo[k, i], 0.0) * (1.0 + clearance_margin) + problem.foot_radius
                lower[a] = floor - data.oMf[frame].translation[2] + jz @ x[a * nj : (a + 1) * nj]
            res = proxsuite.proxqp.dense.solve(
                hessian,
                gradient,
                None,
                None,
                np.vstack([rows, np.eye(m * nj)]),
                np.concatenate([lower, lo_q]),
                np.concatenate([np.full(m, 1e20), hi_q]),
                eps_abs=1e-10,
            )
            if res.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.isfinite(res.x).all():
                break
            x = np.asarray(res.x)
        q[free[:, None], joints[None, :]] = x.reshape(m, nj)
    q[n, nrq:] = q[0, nrq:]
    return q


def _cyclic_second_difference(n: int) -> np.ndarray:
    """(n, n): row k takes ``x_k+1 - 2 x_k + x_k-1`` of a periodic sequence of n nodes."""
    eye = np.eye(n)
    return np.roll(eye, 1, axis=1) - 2 * eye + np.roll(eye, -1, axis=1)


def _node_lower_bounds(problem, block: str) -> np.ndarray:
    """(N, size) lower bounds of one per-node constraint block of the problem."""
    return np.array(
        [problem.lbg[start : start + size] for name, start, size in problem.constraint_blocks if name == block]
    )


def naive_guess(problem) -> np.ndarray:
    """Standing pose at every node (x = 0), zero velocities, accelerations, forces and commands."""
    n = problem.N
    q = np.tile(problem.robot.q_standing, (n + 1, 1))
    zeros = np.zeros
    return problem.pack(q, zeros((n + 1, problem.nv)), zeros((n, problem.nu)), zeros((n, problem.nf, 3)))


def neighbour_guess(problem, gait) -> np.ndarray:
    """Initial guess from a solved gait (``ocp.gaitfile.Gait``) of the same robot at another speed."""
    if gait.q.shape[1] != problem.nq:
        raise OcpError(f"neighbour gait has nq = {gait.q.shape[1]}, the problem {problem.nq}")
    n_old = gait.a.shape[0]
    phase_new = np.arange(problem.N + 1) / problem.N
    phase_old = np.arange(n_old + 1) / n_old
    q = np.empty((problem.N + 1, problem.nq))
    for j in range(problem.nq):
        q[:, j] = np.interp(phase_new, phase_old, gait.q[:, j])
    stretch = problem.stride_length_m / gait.stride_length_m
    q[:, 0] = gait.q[0, 0] + (q[:, 0] - gait.q[0, 0]) * stretch
    q[:, 0] -= q[0, 0]
    problem.robot.root_kind.normalize(q)
    f_old = np.concatenate([gait.f, gait.f[:1]])
    f = np.empty((problem.N, problem.nf, 3))
    mid = (np.arange(problem.N) + 0.5) / problem.N
    mid = np.where(mid < 0.5 / n_old, mid + 1.0, mid)
    mid_old = (np.arange(n_old + 1) + 0.5) / n_old
    for i in range(problem.nf):
        for c in range(3):
            f[:, i, c] = np.interp(mid, mid_old, f_old[:, i, c])
    return complete_guess(problem, q, np.where(problem.contact[:, :, None], f, problem.ref_force))
