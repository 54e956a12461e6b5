"""An optimal control problem as data: dynamics, cost, bounds, path constraints, time data.

The problem is written once, independent of how it is transcribed. Everything symbolic is
a CasADi ``Function`` of one time point; the transcription (:mod:`.transcribe`) maps it
over the collocation points of a mesh.

Signatures (column vectors; ``p`` is the problem's known time-varying data at that
point, e.g. inverse-dynamics torques and muscle-tendon lengths, ``n_data`` rows):

- explicit dynamics: ``dynamics(x, u, p) -> xdot`` (``n_states``)
- implicit dynamics: ``dynamics(x, xdot, u, p) -> f`` (``n_states`` residuals, f = 0)
- ``integrand(x, u, p) -> L`` (scalar); the cost is the integral of L over the time
  window plus ``terminal_cost(x_final, t_final)`` if given
- ``path(x, u, p) -> g`` with ``path_lower <= g <= path_upper`` at every collocation point
- ``boundary(x_first, x_last) -> b`` with ``boundary_lower <= b <= boundary_upper``, once
  (periodicity, symmetry, a distance travelled); ``boundary(x_first, x_last, t_final)`` when
  it depends on the final time (a distance travelled at a given speed in a free duration)

With ``data_clock="phase"`` the data are a function of the fraction of the window,
``data(phi)`` with phi in [0, 1] (gait data sampled in percent of the cycle), so they stay
put when the final time is free. With ``average_cost`` the cost is the integral divided by
the window's length (a mean over the window, as paper 000's eq. 20).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

FORMS = ("explicit", "implicit")


def _bounds(name: str, value, n: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(n, default, dtype=float)
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1 and n != 1:
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        raise ValueError(f"OptimalControlProblem: {name!r} has {arr.size} entries, expected {n}")
    if np.isnan(arr).any():
        raise ValueError(f"OptimalControlProblem: {name!r} contains NaN")
    return arr


@dataclass(frozen=True, eq=False)
class OptimalControlProblem:
    """One optimal control problem, transcription-independent.

    Attributes
    ----------
    name : str
    form : {"explicit", "implicit"}
        How ``dynamics`` is written (see the module docstring for the signatures).
    state_names, control_names : tuple of str
    dynamics, integrand : casadi.Function
    t0, tf : float
        Time window, s. With ``free_final_time`` the final time is a variable and ``tf``
        is only its initial guess.
    state_lower, state_upper, control_lower, control_upper : arrays (n_states,), (n_controls,)
    initial_lower, initial_upper, final_lower, final_upper : arrays (n_states,) or None
        Extra bounds on the first and last state (default: the state bounds). Equal lower
        and upper values fix a boundary state.
    path : casadi.Function or None
    path_lower, path_upper : arrays (n_path,)
    data : callable or None
        ``data(t)`` with t of shape (k,) returns the known time-varying inputs, shape
        (n_data, k). ``None`` when the problem has none (``n_data`` = 0).
    n_data : int
    data_clock : {"time", "phase"}
        What ``data`` takes: the time t (s), or the window's fraction phi = (t - t0) / (tf - t0).
        A free final time with data needs "phase".
    free_final_time : tuple (lower, upper) or None
        Bounds of the final time, s, t0 < lower <= upper.
    average_cost : bool
        The integral term divided by the window's length tf - t0 (with a free final time,
        by the variable's).
    terminal_cost : casadi.Function or None
        ``terminal_cost(x_final, t_final) -> scalar``.
    boundary : casadi.Function or None
        ``boundary(x_first, x_last) -> b``, or ``boundary(x_first, x_last, t_final) -> b``,
        one constraint vector linking the ends.
    boundary_lower, boundary_upper : arrays (n_boundary,), default 0 (equalities)
    ipopt_options : dict
        IPOPT settings this problem is known to need, measured (each with its reason in the
        problem's module); they override the transcription's defaults and are overridden
        by a solve's own ``ipopt=`` options.
    """

    name: str
    form: str
    state_names: tuple
    control_names: tuple
    dynamics: ca.Function
    integrand: ca.Function
    t0: float
    tf: float
    state_lower: np.ndarray = None
    state_upper: np.ndarray = None
    control_lower: np.ndarray = None
    control_upper: np.ndarray = None
    initial_lower: np.ndarray | None = None
    initial_upper: np.ndarray | None = None
    final_lower: np.ndarray | None = None
    final_upper: np.ndarray | None = None
    path: ca.Function | None = None
    path_lower: np.ndarray | None = None
    path_upper: np.ndarray | None = None
    data: Callable | None = None
    n_data: int = 0
    data_clock: str = "time"
    free_final_time: tuple | None = None
    average_cost: bool = False
    terminal_cost: ca.Function | None = None
    boundary: ca.Function | None = None
    boundary_lower: np.ndarray | None = None
    boundary_upper: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    ipopt_options: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.form not in FORMS:
            raise ValueError(f"OptimalControlProblem {self.name!r}: form must be one of {FORMS}, "
                             f"got {self.form!r}")
        nx, nu = self.n_states, self.n_controls
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_("state_lower", _bounds("state_lower", self.state_lower, nx, -np.inf))
        set_("state_upper", _bounds("state_upper", self.state_upper, nx, np.inf))
        set_("control_lower", _bounds("control_lower", self.control_lower, nu, -np.inf))
        set_("control_upper", _bounds("control_upper", self.control_upper, nu, np.inf))
        for k, base in (("initial_lower", self.state_lower), ("initial_upper", self.state_upper),
                        ("final_lower", self.state_lower), ("final_upper", self.state_upper)):
            v = getattr(self, k)
            set_(k, base.copy() if v is None else _bounds(k, v, nx, 0.0))
        n_in = 3 if self.form == "explicit" else 4
        if self.dynamics.n_in() != n_in:
            raise ValueError(f"OptimalControlProblem {self.name!r}: {self.form} dynamics must "
                             f"take {n_in} inputs, got {self.dynamics.n_in()}")
        if self.path is not None:
            ng = self.path.size1_out(0)
            set_("path_lower", _bounds("path_lower", self.path_lower, ng, 0.0))
            set_("path_upper", _bounds("path_upper", self.path_upper, ng, 0.0))
        if self.boundary is not None:
            if (self.boundary.n_in() not in (2, 3) or any(self.boundary.size_in(i) != (nx, 1) for i in range(2))
                    or (self.boundary.n_in() == 3 and self.boundary.size_in(2) != (1, 1))):
                raise ValueError(f"OptimalControlProblem {self.name!r}: boundary must take (x_first, "
                                 f"x_last), each of {nx} states, and optionally the scalar t_final")
            nb = self.boundary.size1_out(0)
            set_("boundary_lower", _bounds("boundary_lower", self.boundary_lower, nb, 0.0))
            set_("boundary_upper", _bounds("boundary_upper", self.boundary_upper, nb, 0.0))
        if not self.tf > self.t0:
            raise ValueError(f"OptimalControlProblem {self.name!r}: tf ({self.tf}) must be after "
                             f"t0 ({self.t0})")
        if self.data_clock not in ("time", "phase"):
            raise ValueError(f"OptimalControlProblem {self.name!r}: data_clock must be 'time' or "
                             f"'phase', got {self.data_clock!r}")
        if self.free_final_time is not None:
            ft = tuple(np.asarray(self.free_final_time, float).reshape(-1))
            if len(ft) != 2 or not (self.t0 < ft[0] <= ft[1]) or not np.isfinite(ft).all():
                raise ValueError(f"OptimalControlProblem {self.name!r}: free_final_time must be "
                                 f"(lower, upper) with t0 ({self.t0}) < lower <= upper, finite; got "
                                 f"{self.free_final_time!r}")
            set_("free_final_time", ft)
            if self.data is not None and self.data_clock != "phase":
                raise ValueError(f"OptimalControlProblem {self.name!r}: time-varying data with a free "
                                 f"final time must be given in phase (data_clock='phase', data(phi) "
                                 f"with phi the window's fraction); or fix the time window")
        for lo, hi, what in ((self.state_lower, self.state_upper, "state"),
                             (self.control_lower, self.control_upper, "control"),
                             (self.initial_lower, self.initial_upper, "initial state"),
                             (self.final_lower, self.final_upper, "final state")):
            names = self.state_names if what != "control" else self.control_names
            bad = [names[i] for i in np.flatnonzero(lo > hi)]
            if bad:
                raise ValueError(f"OptimalControlProblem {self.name!r}: {what} lower bounds exceed "
                                 f"upper bounds for {bad}")

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_controls(self) -> int:
        return len(self.control_names)

    @property
    def n_boundary(self) -> int:
        return 0 if self.boundary is None else self.boundary.size1_out(0)

    @property
    def n_path(self) -> int:
        return 0 if self.path is None else self.path.size1_out(0)

    @property
    def boundary_takes_time(self) -> bool:
        return self.boundary is not None and self.boundary.n_in() == 3

    def data_at(self, t, tf: float | None = None) -> np.ndarray:
        """Known data at times ``t``, shape (n_data, len(t)); ``tf`` the window's end when it
        is not the problem's (a free final time's solution)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        if self.data is None:
            return np.zeros((0, t.size))
        tf = self.tf if tf is None else float(tf)
        lo, hi = min(self.t0, tf), max(self.t0, tf)
        if t.min() < lo - 1e-9 or t.max() > hi + 1e-9:
            raise ValueError(f"OptimalControlProblem {self.name!r}: data asked for outside "
                             f"[{lo}, {hi}] s")
        return self.data_at_fraction((t - self.t0) / (tf - self.t0)) if self.data_clock == "phase" \
            else self._checked(self.data(t), t.size)

    def data_at_fraction(self, phi) -> np.ndarray:
        """Known data at fractions ``phi`` of the window, shape (n_data, len(phi))."""
        phi = np.asarray(phi, dtype=float).reshape(-1)
        if self.data is None:
            return np.zeros((0, phi.size))
        if self.data_clock == "time":
            return self._checked(self.data(self.t0 + phi * (self.tf - self.t0)), phi.size)
        return self._checked(self.data(np.clip(phi, 0.0, 1.0)), phi.size)

    def _checked(self, out, k: int) -> np.ndarray:
        out = np.asarray(out, dtype=float)
        if out.shape != (self.n_data, k):
            raise ValueError(f"OptimalControlProblem {self.name!r}: data returned shape "
                             f"{out.shape}, expected {(self.n_data, k)}")
        return out
