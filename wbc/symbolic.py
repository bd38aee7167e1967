"""What a task's or constraint's ``symbolic(T, R)`` reads: CasADi SX stand-ins for one tick.

``T`` holds the tick terms (:func:`wbc.compiled_terms.term_layout`: ``M``, ``h``, ``J_feet`` stacked
to 3 nf x nv, per-foot vectors stacked to 3 nf, ``B``, ``q``, ``v``, ``nv``...), ``R`` the reference
(:class:`~wbc.reference.WbcReference` packed into one vector). :mod:`wbc.compiled_qp` composes the
parts' expressions into the generated assembly; :func:`evaluate` gives their values at one tick (for
inspection and tests).
"""

from __future__ import annotations

import math

import numpy as np

from wbc.compiled_terms import term_layout


class _Namespace:
    pass


#: per-foot (or per-hip) vectors, read as one stacked column (3 per foot)
_STACKED = frozenset({"dJv_feet", "p_feet", "v_feet", "p_hips"})


def _rows(seg, shape):
    """SX column ``seg`` holding a row-major array of ``shape`` as an SX matrix (3-D: stacked rows)."""
    import casadi as ca

    if len(shape) == 1:
        return seg
    if len(shape) == 2:
        return ca.reshape(seg, shape[1], shape[0]).T
    return ca.reshape(seg, shape[2], shape[0] * shape[1]).T


class SymbolicTick:
    """SX stand-ins ``T`` (terms) and ``R`` (reference) with the attributes the ``symbolic`` methods read.

    Terms: arrays of the tick terms as matrices (``J_feet`` stacked to 3 nf x nv, per-foot vectors
    stacked to 3 nf), plus ``B`` (nv x nu), ``q``, ``v``, ``nv``. Reference: ``contact`` (0/1 per
    foot), ``forces``, feet targets stacked to 3 nf, trunk targets, joint targets with zeros for the
    absent feed-forwards (ones for an absent joint weight scale), ``posture_on`` (0 without a
    posture target), ``trunk_weight_scale`` and ``trunk_heading`` (cos, sin of the trunk task's yaw)."""

    def __init__(self, robot, zeros: dict[str, np.ndarray] | None = None) -> None:
        """``zeros``: term name -> bool array of its shape, entries that are structurally zero
        (:func:`structural_zeros`); they become structural zeros of the SX stand-ins, so that the
        generated code skips every product with them (a tree's mass matrix, a foot's Jacobian on
        the other legs' joints, the trunk's on every joint)."""
        import casadi as ca

        nf = len(robot.feet)
        nj = robot.nv - robot.state_map.n_root_v
        self.q = ca.SX.sym("q", robot.nq)
        self.v = ca.SX.sym("v", robot.nv)
        self.term_layout = term_layout(robot)
        self.n_terms = sum(int(np.prod(s)) for _, s in self.term_layout)
        self.terms = ca.SX.sym("terms", self.n_terms)
        T = self.T = _Namespace()
        r = 0
        for name, shape in self.term_layout:
            k = int(np.prod(shape))
            seg = self.terms[r : r + k]
            mat = seg if name in _STACKED else _rows(seg, shape)
            if zeros is not None and name in zeros:
                mat = ca.sparsify(mat * ca.DM(np.where(zeros[name], 0.0, 1.0).reshape(mat.shape)))
            setattr(T, name, mat)
            r += k
        T.B = T.stroke_jacobian.T
        T.q, T.v, T.nv = self.q, self.v, robot.nv
        #: reference vector layout: (name, size); :meth:`pack` fills it from a WbcReference
        self.ref_layout = [
            ("contact", nf),
            ("forces", 3 * nf),
            ("trunk_position", 3),
            ("trunk_rotation", 9),
            ("trunk_velocity", 6),
            ("trunk_acceleration", 6),
            ("feet_position", 3 * nf),
            ("feet_velocity", 3 * nf),
            ("feet_acceleration", 3 * nf),
            ("joint_positions", nj),
            ("joint_velocities", nj),
            ("joint_accelerations", nj),
            ("joint_weight_scale", nj),
            ("posture_on", 1),
            ("trunk_weight_scale", 1),
            ("trunk_heading", 2),
        ]
        self.n_ref = sum(k for _, k in self.ref_layout)
        # what :meth:`pack` writes for absent joint references, and its last four numbers
        self._pack_zeros, self._pack_ones, self._pack_tail = np.zeros(nj), np.ones(nj), np.zeros(4)
        self.ref = ca.SX.sym("ref", self.n_ref)
        R = self.R = _Namespace()
        self._slices = {}
        r = 0
        for name, k in self.ref_layout:
            setattr(R, name, self.ref[r : r + k])
            self._slices[name] = slice(r, r + k)
            r += k
        R.trunk_rotation = _rows(R.trunk_rotation, (3, 3))
        R.posture_on, R.trunk_weight_scale = R.posture_on[0], R.trunk_weight_scale[0]

    @property
    def inputs(self) -> list:
        """The SX inputs of a generated function, in order: q, v, terms, reference."""
        return [self.q, self.v, self.terms, self.ref]

    def pack(self, ref, out: np.ndarray) -> None:
        """Write ``ref`` (a :class:`~wbc.reference.WbcReference`) into the reference vector ``out``
        (one concatenation into ``out``, in :attr:`ref_layout`'s order; absent joint references are
        zeros, weight scales ones)."""
        zeros, ones, tail = self._pack_zeros, self._pack_ones, self._pack_tail
        on = ref.joint_positions is not None
        tail[0] = 1.0 if on else 0.0
        tail[1] = ref.trunk_weight_scale
        tail[2], tail[3] = math.cos(ref.trunk_heading_rad), math.sin(ref.trunk_heading_rad)
        np.concatenate(
            (
                ref.contact,
                ref.forces_n.reshape(-1),
                ref.trunk_position_m,
                ref.trunk_rotation.reshape(-1),
                ref.trunk_velocity,
                ref.trunk_acceleration,
                ref.feet_position_m.reshape(-1),
                ref.feet_velocity.reshape(-1),
                ref.feet_acceleration.reshape(-1),
                ref.joint_positions if on else zeros,
                ref.joint_velocities if ref.joint_velocities is not None else zeros,
                ref.joint_accelerations if ref.joint_accelerations is not None else zeros,
                ref.joint_weight_scale if ref.joint_weight_scale is not None else ones,
                tail,
            ),
            out=out,
            casting="unsafe",
        )

    def pack_terms(self, terms) -> np.ndarray:
        """The terms vector of ``terms``: any object with the arrays of :func:`term_layout` (the
        stroke Jacobian read as ``B.T``, which every terms object has)."""

        def array(name):
            return terms.B.T if name == "stroke_jacobian" else getattr(terms, name)

        return np.concatenate([np.asarray(array(name), dtype=float).reshape(-1) for name, _ in self.term_layout])


def structural_zeros(terms, samples: int = 3) -> dict[str, np.ndarray]:
    """Term name -> bool array of its shape: the entries that are exactly zero at ``samples``
    random states (configurations moved from standing along a random tangent of 0.3 per
    coordinate, the root's orientation included; random velocities), i.e. structurally zero.
    ``terms``: a :class:`~wbc.compiled_terms.CompiledTickTerms`; it is left at the last state."""
    import pinocchio as pin

    robot = terms.robot
    rng = np.random.default_rng(0)
    layout = term_layout(robot)
    zero = {name: np.ones(shape, dtype=bool) for name, shape in layout}
    for _ in range(samples):
        q = pin.integrate(robot.model, robot.q_standing, rng.normal(scale=0.3, size=robot.nv))
        terms.update(q, rng.normal(scale=0.5, size=robot.nv))
        for name, _ in layout:
            zero[name] &= np.asarray(getattr(terms, name)) == 0.0
    return {name: z for name, z in zero.items() if z.any()}


def evaluate(robot, exprs, terms, ref) -> list[np.ndarray]:
    """The values of ``exprs(T, R)`` (a function returning a sequence of SX expressions or None) at
    the tick ``terms`` (updated at some (q, v)) and reference ``ref``, in CasADi's virtual machine,
    as 2-D arrays (vectors are columns); None stays None."""
    import casadi as ca

    sym = SymbolicTick(robot)
    out = list(exprs(sym.T, sym.R))
    present = [i for i, e in enumerate(out) if e is not None]
    fn = ca.Function("evaluate", sym.inputs, [ca.SX(out[i]) for i in present])
    r = np.zeros(sym.n_ref)
    sym.pack(ref, r)
    values = fn(terms.q, terms.v, sym.pack_terms(terms), r)
    values = values if isinstance(values, (list, tuple)) else [values]
    for i, val in zip(present, values, strict=True):
        out[i] = np.array(ca.DM(val).full())
    return out
