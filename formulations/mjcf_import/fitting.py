"""Smooth surrogates of MuJoCo's muscle paths: polynomials in the independent coordinates
each tendon spans, fitted by least squares to MuJoCo's lengths and moment arms; their
held-out errors inside the ranges and at the edges and corners, and the jumps MuJoCo's own
path makes where its wrapping switches (:func:`path_jumps`)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.paths import PolynomialPath
from ..skeletons.coupled import CoupledTree
from .options import ImportOptions


@dataclass(frozen=True)
class PathFit:
    """A muscle's path surrogate and its held-out errors.

    Attributes
    ----------
    muscle : str
    coordinates : tuple of int
        Independent coordinates the tendon spans.
    exponents : tuple of tuple of int
        Monomials, one exponent per spanned coordinate.
    coefficients : tuple of float
        In scaled coordinates z = (q - centre) / half_width.
    centre, half_width : tuple of float
    rms_length_mm, max_length_mm, rms_moment_arm_mm, max_moment_arm_mm : float
        Errors on held-out postures against MuJoCo's lengths and moment arms.
    min_length_m, max_length_m : float
        MuJoCo's shortest and longest length of the tendon over every sampled posture.
    max_jump_mm : float
        The largest jump found in MuJoCo's own length of the tendon (:func:`path_jumps`);
        below :data:`JUMP_MM` the path is taken as continuous.
    jump_at : tuple of float
        The spanned coordinates (``coordinates`` order) midway across that jump.
    edge_max_length_mm, edge_max_moment_arm_mm : float
        Largest errors at the edges and corners of the ranges (:func:`edge_postures`),
        where a polynomial fitted inside is worst.
    edge_moment_arm_share : float
        ``edge_max_moment_arm_mm`` over the muscle's largest |moment arm| there.
    """

    muscle: str
    coordinates: tuple
    exponents: tuple
    coefficients: tuple
    centre: tuple
    half_width: tuple
    rms_length_mm: float
    max_length_mm: float
    rms_moment_arm_mm: float
    max_moment_arm_mm: float
    min_length_m: float = math.nan
    max_length_m: float = math.nan
    max_jump_mm: float = math.nan
    jump_at: tuple = ()
    edge_max_length_mm: float = math.nan
    edge_max_moment_arm_mm: float = math.nan
    edge_moment_arm_share: float = math.nan

    @property
    def over_thresholds(self) -> str:
        """What of this fit is over :data:`FIT_LENGTH_MM` or :data:`FIT_MOMENT_ARM_SHARE`
        at the edges and corners of the ranges ('' if neither)."""
        out = []
        if self.edge_max_length_mm > FIT_LENGTH_MM:
            out.append(f"length off by up to {self.edge_max_length_mm:.3g} mm")
        if self.edge_moment_arm_share > FIT_MOMENT_ARM_SHARE:
            out.append(f"moment arm off by up to {self.edge_max_moment_arm_mm:.3g} mm "
                       f"({100 * self.edge_moment_arm_share:.0f} % of its largest)")
        return ", ".join(out)

    @property
    def discontinuous(self) -> bool:
        """MuJoCo's path of this muscle jumps by more than :data:`JUMP_MM`."""
        return self.max_jump_mm > JUMP_MM

    @property
    def polynomial(self) -> PolynomialPath:
        """The surrogate as a :class:`~formulations.model.paths.PolynomialPath`."""
        return PolynomialPath(self.coordinates, self.exponents, self.coefficients, self.centre,
                              self.half_width)

    def length(self, q):
        """The surrogate length of the path (m) at independent coordinates q (expressions)."""
        return self.polynomial.length(q)


def _monomials(k: int, degree: int) -> tuple:
    return tuple(e for d in range(degree + 1) for e in itertools.product(range(d + 1), repeat=k)
                 if sum(e) == d)


class _Sampler:
    """MuJoCo tendon lengths and reduced moment arms at independent coordinates."""

    def __init__(self, model, coupled: CoupledTree):
        import mujoco

        self.m, self.d = model, mujoco.MjData(model)
        self.coupled = coupled
        q = ca.SX.sym("q", coupled.n_dof)
        phi = coupled.full_positions(q)
        self.phi = ca.Function("phi", [q], [phi, ca.jacobian(phi, q)])
        tree_names = coupled.tree.joint_names
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in tree_names]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.vadr = np.array([model.jnt_dofadr[j] for j in jid])

    def __call__(self, q):
        import mujoco

        phi, J = (np.asarray(v) for v in self.phi(q))
        self.d.qpos[:] = self.m.qpos0
        self.d.qpos[self.qadr] = phi.ravel()
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)
        mujoco.mj_tendon(self.m, self.d)
        dense = np.zeros((self.m.ntendon, self.m.nv))
        mujoco.mju_sparse2dense(dense, self.d.ten_J, self.m.ten_J_rownnz, self.m.ten_J_rowadr,
                                self.m.ten_J_colind)
        # dL/dq_r = ten_J[:, dofs of the tree joints] @ dphi/dq_r
        return self.d.ten_length.copy(), dense[:, self.vadr] @ J


#: Pairs of nearby postures :func:`path_jumps` compares, and how far apart (a share of
#: each coordinate's range, uniformly at random in +-).
JUMP_PAIRS, JUMP_STEP = 2000, 0.02


#: A length change this much beyond the moment arms' prediction is a jump, mm. On paths
#: without one the trapezoidal prediction is good to about 1e-3 mm at these steps
#: (median over the muscles of MyoSuite's elbow, hand, arm and legs: 5e-4 to 3e-3 mm).
JUMP_MM = 0.1


#: Halvings of a pair's spacing :func:`path_jumps` makes to tell a jump from a path that
#: curves sharply: 30 take the spacing from 2 % of a range to about 2e-11 of it.
REFINE_LEVELS = 30


def sample_many(sample, Q) -> list:
    """``sample`` at every posture of ``Q``: in one call where the sampler has ``many`` (an
    OpenSim worker answers a batch at once), else one by one."""
    many = getattr(sample, "many", None)
    return many(Q) if many is not None else [sample(q) for q in Q]


def _residual(sample, qa, qb, t) -> float:
    (La, Ra), (Lb, Rb) = sample(qa), sample(qb)
    return abs(float(Lb[t] - La[t] - 0.5 * (Ra[t] + Rb[t]) @ (qb - qa)))


def refine_jump(sample, qa, qb, t, levels: int = REFINE_LEVELS) -> tuple[float, np.ndarray]:
    """(residual, posture) of tendon ``t`` after halving the segment ``qa``-``qb``
    ``levels`` times, keeping the half with the larger residual each time. A jump in
    length stays in one half at its full size however short the segment gets; a path that
    is continuous there (however sharply its moment arm curves) leaves a residual that
    shrinks with the cube of the spacing, and a kink in it (a moment arm that jumps) with
    its square."""
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    for _ in range(levels):
        qm = 0.5 * (qa + qb)
        if _residual(sample, qa, qm, t) >= _residual(sample, qm, qb, t):
            qb = qm
        else:
            qa = qm
    return _residual(sample, qa, qb, t), 0.5 * (qa + qb)


def path_jumps(sample, bounds, tendons, rng, pairs: int = JUMP_PAIRS, step: float = JUMP_STEP):
    """(largest jump (m), posture at it) of each tendon in ``tendons``.

    ``sample(q)`` returns (lengths of every tendon, moment arms dL/dq [tendon, coordinate]).
    For each of ``pairs`` random postures q and a neighbour q' (each coordinate moved by
    up to ``step`` of its range), the residual is |L(q') - L(q) - (R(q) + R(q')) (q' - q) / 2|:
    the trapezoidal rule on the moment arms predicts a continuous path's change to third
    order in the step, so what remains is the path's jump between the two, or the error of
    that prediction where the path curves sharply. A jump is a discontinuity that persists
    as the spacing shrinks, so the pair with the largest residual, where that is above a
    tenth of :data:`JUMP_MM`, is refined (:func:`refine_jump`) and its refined residual is
    the jump. A jump is found where some pair straddles it (on MyoSuite's jumping tendons
    1-19 of 2000 pairs did); one no pair crosses is not.
    """
    bounds = np.asarray(bounds, float)
    width = bounds[:, 1] - bounds[:, 0]
    Q = bounds[:, 0] + rng.uniform(0, 1, (pairs, len(bounds))) * width
    Q2 = np.clip(Q + step * width * rng.uniform(-1, 1, Q.shape), bounds[:, 0], bounds[:, 1])
    a, b = sample_many(sample, Q), sample_many(sample, Q2)
    L1, L2 = np.array([v[0] for v in a]), np.array([v[0] for v in b])
    R = np.array([v[1] for v in a]) + np.array([v[1] for v in b])
    jump = np.abs(L2 - L1 - 0.5 * np.einsum("ntc,nc->nt", R, Q2 - Q))[:, list(tendons)]
    worst = np.argmax(jump, axis=0)
    out = []
    for i, (t, k) in enumerate(zip(tendons, worst)):
        if jump[k, i] > 0.1 * JUMP_MM * 1e-3:
            out.append(refine_jump(sample, Q[k], Q2[k], t))
        else:
            out.append((float(jump[k, i]), 0.5 * (Q[k] + Q2[k])))
    return out


#: A fit whose length is off by more than this (mm) at the edges and corners of the ranges,
#: or whose moment arm is off by more than this share of its largest there, is warned of.
FIT_LENGTH_MM, FIT_MOMENT_ARM_SHARE = 1.0, 0.05


#: Postures at the edges and corners of the ranges :func:`edge_postures` draws.
EDGE_POSTURES = 400


def edge_postures(bounds, rng, n: int = EDGE_POSTURES) -> np.ndarray:
    """Postures on the boundary of the box of ranges: every corner (each coordinate at its
    lower or upper limit) where there are at most ``n / 2`` of them, else ``n / 2`` random
    corners; and ``n / 2`` edge postures (each coordinate at a limit with probability 1/2,
    the others uniform within range)."""
    bounds = np.asarray(bounds, float)
    k = len(bounds)
    lo, hi = bounds[:, 0], bounds[:, 1]
    if 2 ** k <= n // 2:
        corners = np.array(list(itertools.product((0, 1), repeat=k)), float)
    else:
        corners = rng.integers(0, 2, (n // 2, k)).astype(float)
    edges = rng.uniform(0, 1, (n // 2, k))
    at = rng.uniform(0, 1, edges.shape) < 0.5
    edges[at] = np.round(rng.uniform(0, 1, int(at.sum())))
    return lo + np.vstack([corners, edges]) * (hi - lo)


#: Most polynomial terms a path surrogate may have (degree is lowered until it fits).
MAX_TERMS = 210


def _design(data, t, span, exps, centre, half):
    """Rows of lengths and of moment arms (dL/dq_c of each spanned c) for tendon t;
    ``data`` is (Q [n, n_dof], L [n, ntendon], R [n, ntendon, n_dof])."""
    Q, L, R = data
    sp = list(span)
    E = np.array(exps, int).reshape(len(exps), len(span))
    Z = (Q[:, sp] - centre[sp]) / half[sp]                       # (n, k)
    AL = np.prod(Z[:, None, :] ** E[None, :, :], axis=2)          # (n, terms)
    blocks, yR = [], []
    for ci, c in enumerate(span):
        Ed = E.copy()
        Ed[:, ci] = np.maximum(Ed[:, ci] - 1, 0)
        blocks.append(E[:, ci] * np.prod(Z[:, None, :] ** Ed[None, :, :], axis=2) / half[c])
        yR.append(R[:, t, c])
    AR = np.vstack(blocks) if blocks else np.zeros((0, len(exps)))
    return AL, L[:, t], AR, (np.concatenate(yR) if yR else np.zeros(0))


def fit_paths(model, coupled: CoupledTree, tendons, names, options: ImportOptions, sampler=None) -> tuple:
    """A :class:`PathFit` per muscle (``tendons``: MuJoCo tendon ids, ``names``: muscles).

    ``sampler(q) -> (lengths of every tendon, dL/dq [tendon, coordinate])`` at independent
    coordinates q is the ground truth (default: MuJoCo's ``model``; an OpenSim model's own
    paths through :class:`~formulations.osim_import.paths.OpenSimPathSampler`, whose ``many``
    answers a batch).

    The degree is, per muscle, the lowest of 1 .. ``path_degree`` (at most :data:`MAX_TERMS`
    terms) whose moment-arm error on a validation set, drawn apart from the fitting
    postures, is within 10 % of the best degree's; the recorded errors are on a third,
    held-out set.
    """
    rng = np.random.default_rng(options.seed)
    bounds = np.array([j.range if j.range is not None else (-math.pi, math.pi)
                       for j in coupled.independent_joints], float)
    sample = sampler if sampler is not None else _Sampler(model, coupled)

    def postures(n):
        return bounds[:, 0] + rng.uniform(0, 1, (n, len(bounds))) * (bounds[:, 1] - bounds[:, 0])

    probe = sample_many(sample, postures(200))
    spans = [np.where(np.max(np.abs(np.array([p[1][t] for p in probe])), axis=0) > 1e-4)[0]
             for t in tendons]
    widest = max((min(len(_monomials(len(s), options.path_degree)), MAX_TERMS) for s in spans), default=1)
    n_fit = options.fit_postures or max(600, 40 * widest)
    def data(n, edges=0):
        Q = postures(n) if not edges else np.vstack([postures(n - edges), edge_postures(bounds, rng, edges)])
        out = sample_many(sample, Q)
        return Q, np.array([o[0] for o in out]), np.array([o[1] for o in out])

    train = data(n_fit, int(round(options.edge_share * n_fit)))
    valid, test = data(max(100, options.test_postures // 2)), data(options.test_postures)
    EQ = edge_postures(bounds, rng)
    edge_out = sample_many(sample, EQ)
    edge = (EQ, np.array([o[0] for o in edge_out]), np.array([o[1] for o in edge_out]))
    centre = bounds.mean(axis=1)
    half = np.maximum((bounds[:, 1] - bounds[:, 0]) / 2, 1e-6)
    jumps = path_jumps(sample, bounds, tendons, rng)
    fits = []
    for t, name, span, (jump, at) in zip(tendons, names, spans, jumps):
        span = tuple(int(c) for c in span)
        tried = []
        for degree in range(1, options.path_degree + 1):
            exps = _monomials(len(span), degree)
            if len(exps) > MAX_TERMS and tried:
                break
            AL, yL, AR, yR = _design(train, t, span, exps, centre, half)
            A, y = (np.vstack([AL, AR]), np.concatenate([yL, yR])) if len(AR) else (AL, yL)
            coef = np.linalg.lstsq(A, y, rcond=None)[0]
            VL, vL, VR, vR = _design(valid, t, span, exps, centre, half)
            err = np.sqrt(np.mean((VR @ coef - vR) ** 2)) if len(VR) else np.sqrt(np.mean((VL @ coef - vL) ** 2))
            tried.append((err, exps, coef))
        # the lowest degree within 10 % of the best validation error: fewer terms for about
        # the same accuracy (every term costs in each evaluation and its derivatives)
        floor = min(e for e, _, _ in tried)
        _, exps, coef = next(t for t in tried if t[0] <= 1.1 * floor + 1e-12)
        TL, tL, TR, tR = _design(test, t, span, exps, centre, half)
        eL = TL @ coef - tL
        eR = (TR @ coef - tR) if len(TR) else np.zeros(0)
        # the surrogate's moment arms about coordinates the tendon does not span are zero
        others = [c for c in range(coupled.n_dof) if c not in span]
        if others:
            eR = np.concatenate([eR, test[2][:, t, others].ravel()])
        eR = eR if eR.size else np.zeros(1)
        EL, eL_, ER, eR_ = _design(edge, t, span, exps, centre, half)
        edge_len = float(1e3 * np.max(np.abs(EL @ coef - eL_)))
        edge_ma = float(1e3 * np.max(np.abs(ER @ coef - eR_))) if len(ER) else 0.0
        biggest = float(1e3 * np.max(np.abs(edge[2][:, t, :]))) if edge[2].size else 0.0
        lengths = np.concatenate([train[1][:, t], valid[1][:, t], test[1][:, t]])
        fits.append(PathFit(name, span, tuple(tuple(int(k) for k in e) for e in exps),
                            tuple(float(c) for c in coef),
                            tuple(float(centre[c]) for c in span), tuple(float(half[c]) for c in span),
                            float(1e3 * np.sqrt(np.mean(eL ** 2))), float(1e3 * np.max(np.abs(eL))),
                            float(1e3 * np.sqrt(np.mean(eR ** 2))), float(1e3 * np.max(np.abs(eR))),
                            float(lengths.min()), float(lengths.max()), float(1e3 * jump),
                            tuple(float(at[c]) for c in span), edge_len, edge_ma,
                            edge_ma / biggest if biggest > 0 else 0.0))
    return tuple(fits)


def fit_warnings(fits, coupled: CoupledTree, options: ImportOptions, source: str = "MuJoCo") -> list[str]:
    """One line per path fit over the thresholds at the edges and corners of the ranges, and
    per path the ground truth (``source``: MuJoCo, OpenSim) itself makes jump, each with what to do."""
    out = []
    names = [j.name for j in coupled.independent_joints]
    for f in fits:
        over = f.over_thresholds
        if over:
            raise_degree = (f"raise the path degree (now {options.path_degree}, at most 6) or "
                            if options.path_degree < 6 else "")
            out.append(f"path fit of {f.muscle}: {over} at the edges and corners of the joint ranges "
                       f"(RMS inside {f.rms_moment_arm_mm:.3g} mm); {raise_degree}narrow the ranges of "
                       f"{', '.join(names[c] for c in f.coordinates)} to what the motions need")
        if f.discontinuous:
            at = ", ".join(f"{names[c]} {v:.3g}" for c, v in zip(f.coordinates, f.jump_at))
            out.append(f"{source}'s own path of {f.muscle} jumps by {f.max_jump_mm:.3g} mm near ({at}): its "
                       f"wrapping or a conditional point switches there; no smooth surrogate follows a jump, so "
                       f"the forms differ from {source}'s model near it (check the wrapping objects and path "
                       f"points)")
    return out
