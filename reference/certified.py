"""Certified references: two independent tight-tolerance stiff solvers must agree.

:func:`certified_reference` solves a scenario twice and compares the joint angles on
a uniform grid (default every 1 ms):

===================  ==========================================  ===================================
forms given          primary solver                              secondary solver (``secondary``)
===================  ==========================================  ===================================
an explicit form     scipy ``Radau`` on xdot = F(x, u), exact    ``"cvodes"`` (default): SUNDIALS
(every built-in      CasADi Jacobian dF/dx                       CVODES (BDF, through CasADi) on the
problem has one)                                                 explicit form; or ``"idas"``:
                                                                 SUNDIALS IDAS on f(x, xdot, u) = 0
only an implicit     ``radau_newton``: scipy ``Radau`` on xdot   ``"idas"`` (default): SUNDIALS IDAS
form                 solved from f by Newton, dF/dx by the       on f(x, xdot, u) = 0
                     implicit function theorem
===================  ==========================================  ===================================

The reference is *certified* when at every grid point and compared state
|q_primary - q_secondary| <= ``tolerance_rad`` + ``tolerance_rel`` max_t |q| (defaults
1e-8 rad and 1e-8: an absolute test for the joint angles of order one of the built-in
models, which scales with each state's magnitude over the scenario for a user model whose
states are of order 1e3; max_t |q| rather than |q(t)|, so a state crossing zero is judged on
its scale); the
largest difference is recorded as ``ref_agreement_deg`` and every error measured against
an uncertified reference says so.

IDAS runs with the state derivatives (algebraic in the embedding) left out of its error
test (``suppress_algebraic``): with them in, on ``kick`` (Spägele's force-velocity curve
has a slope jump at v = 0, crossed many times) IDAS at rtol = atol = 1e-10 agreed with
Radau only to 5.4e-6 deg in 2.4 s; without, to 1.8e-8 deg in 0.04 s. CVODES stays the
default secondary (the explicit form's own check); ``secondary="idas"`` cross-checks the
implicit form itself.

With only an implicit form, Radau on the Newton xdot is the primary, as strong as the
explicit path: on the stiff test-set problems of Mazzia & Magherini's *Test Set for IVP
Solvers* (van der Pol mu = 1000, HIRES, OREGO, ROBER) its end values match the published
ones to 1e-11 mixed error or better and its trajectory lies within 1e-10 relative of Radau
on the explicit form, where IDAS at the same tolerances ends 1e-9 to 1e-8 off and differs
by up to 1.4e-4 (relative to the state's largest magnitude) at the fast transitions of
van der Pol (measured; tests/test_certified_reference.py). A relaxation oscillation's
fronts are that sensitive to a solver's step sequence that neither path certifies van der
Pol or OREGO at rtol 1e-10: the reference then says so. IDAS on ``stiff_arm``'s 4 s ramp
fails to converge at the start of its segment [0.2, 2] s (IDA_CONV_FAIL), so that implicit-only reference
is uncertified although its Radau primary lies within 6e-11 of the explicit path's
(``ramp_short`` certifies).

Users bring their own models as plain CasADi expressions::

    import casadi as ca
    from mskbench.formulations.forms.builders import explicit_from_expressions, implicit_from_expressions
    from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario
    from mskbench.reference import certified_reference

    x, xd, u = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("u", 1)
    ode = explicit_from_expressions(x, u, ca.vertcat(x[1], -4 * x[0] + u), angle_indices=[0])
    dae = implicit_from_expressions(x, xd, u, xd - ca.vertcat(x[1], -4 * x[0] + u),
                                    angle_indices=[0])
    sc = Scenario("s", "", 2.0, (1.0, 0.0), ExcitationSchedule((0.0,), ((0.5,),)))
    ref = certified_reference(sc, explicit=ode, implicit=dae)   # either form alone works too
    ref.certified, ref.agreement_deg, ref([0.5, 1.0])
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np

from mskbench.formulations.forms.consistent import consistent_state_derivative
from mskbench.formulations.model.problem import COORDINATE_UNITS
from mskbench.formulations.model.scenario import Scenario

from .stiff import stiff_reference


@dataclass(frozen=True)
class ReferenceSettings:
    """Tolerances and grid of a certified reference.

    Attributes
    ----------
    rtol, atol : float
        Both solvers' tolerances (default 1e-10).
    grid_step : float
        Spacing of the stored grid, s (default 1 ms).
    tolerance_rad : float
        Absolute part of the certification threshold on the compared states (joint
        angles), rad (default 1e-8).
    tolerance_rel : float
        Relative part (default 1e-8; 0 for a purely absolute test): a state q passes
        where the solvers differ by at most tolerance_rad + tolerance_rel max_t |q(t)|.
    secondary : {"cvodes", "idas", "radau_newton"} or None
        The second solver (None: cvodes when an explicit form is given, else idas; with
        only an implicit form the primary is radau_newton).
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    grid_step: float = 1e-3
    tolerance_rad: float = 1e-8
    secondary: str | None = None
    tolerance_rel: float = 1e-8

    def __post_init__(self):
        if self.secondary not in (None, "cvodes", "idas", "radau_newton"):
            raise ValueError(f"ReferenceSettings.secondary must be 'cvodes', 'idas', "
                             f"'radau_newton' or None, got {self.secondary!r}")
        for name in ("rtol", "atol", "grid_step", "tolerance_rad"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ReferenceSettings.{name} must be a finite number > 0, got {v!r}")
        v = self.tolerance_rel
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"ReferenceSettings.tolerance_rel must be a finite number >= 0, got {v!r}")


@dataclass
class CertifiedReference:
    """A reference trajectory on a uniform grid, with its certification.

    Attributes
    ----------
    name, scenario : str
    t : ndarray (n_t,), s
    x, xdot : ndarray (n_t, n_x)
        States and their derivatives on the grid (primary solver).
    angle_indices : tuple of int
    certified : bool
    agreement_rad : float
        max |angle_primary - angle_secondary| over the grid.
    primary, secondary : str
        Solver names.
    cpu_s : dict
        Process time per solver, s.
    settings : ReferenceSettings
    message : str
    key : str
        Cache key (see :mod:`reference.cache`); empty if not cached.
    from_cache : bool
    """

    name: str
    scenario: str
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    angle_indices: tuple
    certified: bool
    agreement_rad: float
    primary: str
    secondary: str
    cpu_s: dict
    settings: ReferenceSettings
    message: str = ""
    key: str = ""
    from_cache: bool = False
    success: bool = True
    agreement_by_kind: dict = field(default_factory=dict)
    #: A native MuJoCo reference of a model with joint couplings: how far MuJoCo's soft
    #: couplings let the coupled joints give way in its run ({kind: (rad or m, joint, t)}).
    coupling_give: dict = field(default_factory=dict)

    @property
    def agreement_deg(self) -> float:
        return math.degrees(self.agreement_rad)

    def __call__(self, t) -> np.ndarray:
        """States at times ``t`` (s): grid values where t is on the grid, else cubic Hermite
        interpolation from the grid values and derivatives. Shape (len(t), n_x)."""
        t = np.atleast_1d(np.asarray(t, float))
        if np.any(t < self.t[0] - 1e-12) or np.any(t > self.t[-1] + 1e-12):
            raise ValueError(f"times outside the reference span [0, {self.t[-1]}] s")
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        t0, t1 = self.t[k], self.t[k + 1]
        hk = t1 - t0
        s = (t - t0) / hk
        on0 = np.isclose(t, t0, rtol=0, atol=1e-9 * self.settings.grid_step)
        on1 = np.isclose(t, t1, rtol=0, atol=1e-9 * self.settings.grid_step)
        s = np.where(on0, 0.0, np.where(on1, 1.0, s))[:, None]
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        return (h00 * self.x[k] + h10 * hk[:, None] * self.xdot[k]
                + h01 * self.x[k + 1] + h11 * hk[:, None] * self.xdot[k + 1])

    def angles_deg_error(self, t, x) -> np.ndarray:
        """Angle errors (deg) of states ``x`` (n_t, n_x) at times ``t`` against the reference."""
        idx = list(self.angle_indices)
        return np.degrees(np.asarray(x)[:, idx] - self(t)[:, idx])

    def metadata(self) -> dict:
        return {"name": self.name, "scenario": self.scenario, "angle_indices": list(self.angle_indices),
                "certified": self.certified, "agreement_rad": self.agreement_rad,
                "primary": self.primary, "secondary": self.secondary, "cpu_s": self.cpu_s,
                "agreement_by_kind": self.agreement_by_kind, "coupling_give": self.coupling_give,
                "settings": asdict(self.settings), "message": self.message, "key": self.key,
                "success": self.success}


def _kinds(form, idx) -> tuple:
    """The coordinate kind (rotation, translation) of each of ``idx`` (rotations where the
    form's problem does not say)."""
    kinds = getattr(getattr(form, "problem", None), "coordinate_kinds", None)
    return tuple(kinds) if kinds is not None and len(kinds) == len(idx) else ("rotation",) * len(idx)


def _shown(diff, form, idx) -> str:
    """The largest difference of rotations in deg and of translations in mm."""
    kinds = _kinds(form, idx)
    parts = []
    for kind, (unit, scale) in COORDINATE_UNITS.items():
        cols = [i for i, k in enumerate(kinds) if k == kind]
        if cols:
            parts.append(f"{scale * float(np.max(diff[:, cols])):.3g} {unit}")
    return " and ".join(parts)


def reference_grid(duration: float, step: float) -> np.ndarray:
    n = int(math.floor(duration / step + 1e-9))
    t = np.arange(n + 1) * step
    if duration - t[-1] > 1e-9 * step:
        t = np.append(t, duration)
    return t


# -- solvers --------------------------------------------------------------------------
def segments(scenario: Scenario):
    """The scenario split at its excitation's kinks: [(t0, t1), ...]."""
    edges = [0.0, *scenario.excitation.breakpoints(scenario.duration), scenario.duration]
    return list(zip(edges[:-1], edges[1:]))


def grid_in(grid, t0, t1):
    """The grid points in (t0, t1]."""
    return grid[(grid > t0 + 1e-12) & (grid <= t1 + 1e-12)]


def _radau(explicit, scenario, settings, grid):
    ref = stiff_reference(explicit, scenario, rtol=settings.rtol, atol=settings.atol)
    if not ref.success:
        return None, ref.cpu_s, ref.message
    x = ref(grid)
    return x, ref.cpu_s, "ok"


def sundials_dae(form, plugin: str) -> dict:
    """The ``casadi.integrator`` problem of ``form`` for ``plugin`` ("cvodes": x' = F(x, u);
    "idas": x' = z, 0 = f(x, z, u)) with the excitation of one segment as parameters,
    p = (u_a, slope, t_a) and u(t) = u_a + slope (t - t_a)."""
    n, m = form.n_states, form.n_controls
    fn = form.residual if plugin == "idas" else form.rhs
    sym = ca.SX if fn.is_a("SXFunction") else ca.MX  # MX where the model embeds a rootfinder
    x, z, t = sym.sym("x", n), sym.sym("z", n), sym.sym("t")
    p = sym.sym("p", 2 * m + 1)
    u = p[:m] + p[m:2 * m] * (t - p[2 * m])
    if plugin == "idas":
        return {"x": x, "z": z, "p": p, "t": t, "ode": z, "alg": form.residual(x, z, u)}
    return {"x": x, "p": p, "t": t, "ode": form.rhs(x, u)}


def segment_params(scenario: Scenario, t0: float, t1: float) -> np.ndarray:
    """The parameters p of :func:`sundials_dae` on the segment [t0, t1]."""
    ua, ub = scenario.excitation(t0), scenario.excitation(t1)
    return np.concatenate([ua, (ub - ua) / (t1 - t0), [t0]])


def segment_outputs(pts, t1) -> list:
    """Output times of a segment: its grid points, ending at the segment's end."""
    return list(pts) if pts.size and abs(pts[-1] - t1) < 1e-12 else list(pts) + [t1]


def sundials_call(F, args):
    """(result, "") of a ``casadi.integrator`` call, or (None, the solver's last message line)."""
    try:
        return F(**args), ""
    except RuntimeError as exc:
        return None, str(exc).strip().splitlines()[-1][:300]


def sundials_solve(F, args, fallback=None):
    """:func:`sundials_call`; where IDACalcIC failed to polish the Newton xdot (IDA_CONV_FAIL on
    Robertson's problem, IDA_LINESEARCH_FAIL on stiff_arm, measured), once more with
    ``fallback()`` (the same integrator with ``calc_ic`` off) from the Newton xdot alone.
    Returns (result, message, the integrator that ran last, whether it fell back)."""
    res, message = sundials_call(F, args)
    if res is None and fallback is not None and "IDACalcIC" in message:
        F = fallback()
        res, message = sundials_call(F, args)
        return res, message, F, True
    return res, message, F, False


def _sundials(form, scenario, settings, grid, plugin):
    """Integrate with SUNDIALS through casadi.integrator, segment by segment so the
    piecewise-linear excitation is exact (u(t) = u_a + slope (t - t_a) inside a segment)."""
    n = form.n_states
    dae = sundials_dae(form, plugin)
    opts = {"abstol": settings.atol, "reltol": settings.rtol, "max_num_steps": 10 ** 7}
    if plugin == "idas":
        opts["calc_ic"] = True
        # z = xdot is algebraic in this embedding: left out of IDAS's error test, the step
        # is controlled by the states alone. Measured at rtol = atol = 1e-10 against Radau:
        # kick 9.4e-8 -> 3.1e-10 rad (2.4 -> 0.04 s CPU), kick_compliant 4e-11 -> 5e-10,
        # single_mtu 1.4e-9 -> 2.0e-9 rad.
        opts["suppress_algebraic"] = True
    sched = scenario.excitation
    out = np.empty((grid.size, n))
    out[0] = scenario.initial_state
    xa = np.asarray(scenario.initial_state, float)
    row = 1
    start = time.process_time()
    for t0, t1 in segments(scenario):
        ua = sched(t0)
        pts = grid_in(grid, t0, t1)
        F = ca.integrator("reference", plugin, dae, t0, segment_outputs(pts, t1), opts)
        args = {"x0": xa, "p": segment_params(scenario, t0, t1)}
        if plugin == "idas":
            z0, info = consistent_state_derivative(form, xa, ua)
            args["z0"] = z0
        fallback = (lambda: ca.integrator("reference", plugin, dae, t0, segment_outputs(pts, t1),
                                          dict(opts, calc_ic=False))) if plugin == "idas" else None
        res, message, _, _ = sundials_solve(F, args, fallback)
        if res is None:
            return None, time.process_time() - start, f"{plugin} stopped on [{t0:g}, {t1:g}] s: {message}"
        xf = np.asarray(res["xf"]).T
        k = pts.size
        out[row:row + k] = xf[:k]
        row += k
        xa = xf[-1]
    return out, time.process_time() - start, "ok"


class _NewtonExplicit:
    """xdot = F(x, u) of an implicit form, F found by Newton on f(x, xdot, u) = 0 at each
    call (the approach paper 000 used to get its 'correct' result); dF/dx by the implicit
    function theorem, -(df/dxdot)^-1 df/dx."""

    kind = "explicit"

    def __init__(self, implicit):
        self.implicit = implicit
        self.name, self.n_states, self.n_controls = implicit.name, implicit.n_states, implicit.n_controls
        self.angle_indices = implicit.angle_indices
        self.problem = implicit.problem
        self._last = np.zeros(implicit.n_states)
        self.guard = lambda x: 0.0

    def state_derivative(self, x, u):
        xd, info = consistent_state_derivative(self.implicit, x, u, self._last, polish=True)
        if not info["converged"]:
            raise RuntimeError(f"cannot solve f(x, xdot, u) = 0 for xdot (residual {info['residual']:.3g})")
        self._last = xd
        return xd

    def state_jacobian(self, x, u):
        xd = self.state_derivative(x, u)
        _, A, B, C = self.implicit.residual_jacobians(x, xd, u)
        return xd, -np.linalg.solve(B, A), -np.linalg.solve(B, C)


def certified_reference(scenario: Scenario, *, explicit=None, implicit=None,
                        settings: ReferenceSettings | None = None, cache=None) -> CertifiedReference:
    """Solve ``scenario`` with two independent stiff solvers and certify the result.

    Parameters
    ----------
    scenario : Scenario
    explicit : ExplicitForm, optional
    implicit : ImplicitForm, optional
        At least one form; with both, the solvers use different forms.
    settings : ReferenceSettings, optional
    cache : reference.cache.ReferenceCache, optional
        Where to reuse and store references (keyed by model, scenario, settings, versions).
    """
    settings = settings or ReferenceSettings()
    if explicit is None and implicit is None:
        raise ValueError("certified_reference needs explicit= and/or implicit= (a form of the model)")
    if explicit is not None and getattr(explicit, "kind", None) != "explicit":
        raise ValueError("explicit= must be an explicit form (formulations.build_form(p, 'explicit') "
                         "or explicit_from_expressions)")
    if implicit is not None and getattr(implicit, "kind", None) != "implicit":
        raise ValueError("implicit= must be an implicit form (formulations.build_form(p, 'implicit') "
                         "or implicit_from_expressions)")
    some = explicit or implicit
    if len(scenario.initial_state) != some.n_states:
        raise ValueError(f"scenario {scenario.name!r} has {len(scenario.initial_state)} initial "
                         f"states; the model has {some.n_states}")
    if scenario.excitation.n_controls != some.n_controls:
        raise ValueError(f"scenario {scenario.name!r} has {scenario.excitation.n_controls} "
                         f"excitations; the model has {some.n_controls} controls")
    key = ""
    if cache is not None:
        key = cache.key(scenario, settings, explicit=explicit, implicit=implicit)
        hit = cache.load(key)
        if hit is not None:
            return hit
    grid = reference_grid(scenario.duration, settings.grid_step)
    secondary = settings.secondary or ("cvodes" if explicit is not None else "idas")
    need = {"cvodes": explicit, "idas": implicit, "radau_newton": implicit}[secondary]
    if need is None:
        raise ValueError(f"secondary solver {secondary!r} needs the "
                         f"{'explicit' if secondary == 'cvodes' else 'implicit'} form")
    if explicit is not None:
        primary_form = explicit
        first = ("radau", lambda: _radau(explicit, scenario, settings, grid))
    else:
        # Radau on xdot solved from f by Newton (exact dF/dx by the implicit function
        # theorem) is the primary: it lands within 1e-10 relative of Radau on the explicit
        # form, trajectory-wide, on the stiff test-set problems vdpol, hires and orego, where
        # IDAS at the same tolerances is 1e-7 to 1e-4 off at the fast transitions (measured;
        # see tests/test_certified_reference.py). IDAS is the independent second opinion.
        primary_form = _NewtonExplicit(implicit)
        first = ("radau_newton", lambda: _radau(primary_form, scenario, settings, grid))
        if secondary == "radau_newton":
            raise ValueError("with only an implicit form the primary is radau_newton; choose "
                             "secondary='idas' (the default)")
    second = {
        "cvodes": lambda: _sundials(explicit, scenario, settings, grid, "cvodes"),
        "idas": lambda: _sundials(implicit, scenario, settings, grid, "idas"),
        "radau_newton": lambda: _radau(_NewtonExplicit(implicit), scenario, settings, grid),
    }[secondary]
    plan = (first, (secondary, second))
    (n1, run1), (n2, run2) = plan
    x1, c1, m1 = run1()
    x2, c2, m2 = run2()
    idx = list(some.angle_indices)
    success = x1 is not None
    if x1 is None:
        x1 = np.full((grid.size, some.n_states), np.nan)
    if x1 is not None and x2 is not None and success:
        diff = np.abs(x1[:, idx] - x2[:, idx])
        agreement = float(np.max(diff))
        allowed = settings.tolerance_rad + settings.tolerance_rel * np.max(np.abs(x1[:, idx]), axis=0)
        within = bool(np.all(diff <= allowed))
    else:
        agreement, within = math.inf, False
    certified = bool(success and within)
    by_kind = {}
    if math.isfinite(agreement):
        kinds = _kinds(some, idx)
        for kind in ("rotation", "translation"):
            cols = [i for i, k in enumerate(kinds) if k == kind]
            if cols:
                by_kind[kind] = float(np.max(diff[:, cols]))
    if not success:
        message = f"primary solver {n1} failed: {m1}"
    elif x2 is None:
        message = f"uncertified: secondary solver {n2} failed: {m2}"
    elif not certified:
        message = (f"uncertified: {n1} and {n2} differ by {_shown(diff, some, idx)} "
                   f"> {math.degrees(settings.tolerance_rad):.3g} deg + {settings.tolerance_rel:g} max|q|"
                   + (" (translations: the same number in m)" if _kinds(some, idx).count("translation") else ""))
    else:
        message = f"certified: {n1} and {n2} agree to {_shown(diff, some, idx)}"
    if success:
        xdot = np.array([primary_form.state_derivative(xi, scenario.excitation(ti))
                         for ti, xi in zip(grid, x1)])
    else:
        xdot = np.full_like(x1, np.nan)
    ref = CertifiedReference(name=some.name, scenario=scenario.name, t=grid, x=x1, xdot=xdot,
                             angle_indices=tuple(idx), certified=certified, agreement_rad=agreement,
                             agreement_by_kind=by_kind,
                             primary=n1, secondary=n2, cpu_s={n1: c1, n2: c2}, settings=settings,
                             message=message, key=key, success=success)
    if cache is not None and success:
        cache.store(ref)
    return ref
