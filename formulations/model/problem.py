"""What a problem is: a skeleton, muscles on paths, passive joint torques, scenarios.

A :class:`Problem` is the single source of truth from which every form is built
(:mod:`formulations.forms.builders`). Its state vector is laid out as

    x = [q (n_dof), qd (n_dof), muscle 1 states, muscle 2 states, ..., contact states]

(contact states only with a :class:`~formulations.model.contact.GroundContact`: four per
point) and its control vector is the muscle excitations u (one per muscle, in [0, 1]).
Units: rad, rad/s, and each muscle's own state units (normalised or calcium level).
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..muscles.base import MuscleModel
from .contact import GroundContact
from .paths import PolynomialPath, path_derivatives
from .scenario import ExcitationSchedule, Scenario, constant_variant, split_constant
from ..skeletons.planar import PlanarChain
from ..skeletons.tree import RigidBodyTree


@dataclass(frozen=True)
class MusclePath:
    """Where a muscle runs: its length and moment arms as functions of the coordinates.

    Attributes
    ----------
    length : callable q -> expression
        Path (muscle-tendon) length, m.
    moment_arms : callable q -> sequence of expressions, optional
        Signed moment arm about each coordinate, m: a positive arm means tension drives
        the coordinate positive. ``None`` uses the virtual-work identity r = -dl/dq
        (paper 000 eq. 9).
    points : tuple of (segment, along, across), optional
        For a straight-line path: its attachment points, ``segment`` -1 meaning the ground
        (then (along, across) are world x, y). The MuJoCo form turns these into a spatial
        tendon through sites, which represents the path exactly.
    polynomial : PolynomialPath, optional
        The length as a polynomial (fitted paths): ``length`` is its
        :meth:`~formulations.model.paths.PolynomialPath.length`, and every form takes L, its
        gradient and Hessian from its shared monomials.
    """

    length: Callable
    moment_arms: Callable | None = None
    points: tuple | None = None
    polynomial: PolynomialPath | None = None

    @classmethod
    def from_polynomial(cls, polynomial: PolynomialPath, **kw) -> "MusclePath":
        """A path whose length is ``polynomial`` (its derivatives then come from its
        monomials, :mod:`formulations.model.paths`)."""
        return cls(length=polynomial.length, polynomial=polynomial, **kw)

    def arms(self, q, n_dof: int):
        if self.moment_arms is None:
            return -ca.jacobian(self.length(q), q).T
        arms = self.moment_arms(q)
        if len(arms) != n_dof:
            raise ValueError(f"MusclePath.moment_arms returned {len(arms)} arms for {n_dof} coordinates.")
        return ca.vertcat(*arms)


@dataclass(frozen=True)
class Actuator:
    """A muscle model on a path."""

    muscle: MuscleModel
    path: MusclePath


#: How each coordinate kind (:attr:`Problem.coordinate_kinds`) is reported: unit and scale
#: from SI (rad -> deg, m -> mm), in every metric, message and ceiling.
COORDINATE_UNITS = {"rotation": ("deg", math.degrees(1.0)), "translation": ("mm", 1e3)}


@dataclass(frozen=True)
class Problem:
    """A musculoskeletal problem (see module docstring for the state layout).

    Attributes
    ----------
    name, description : str
    skeleton : PlanarChain
    actuators : tuple of Actuator
    passive_torque : callable (q, qd) -> sequence of expressions, optional
        Joint torques that do not come from the muscles (ligaments, capsule), N m.
    coordinate_bounds : tuple of (lo, hi), rad
        The range the problem's definition is meant for (used by tests and scenarios).
    scenarios : dict of name -> callable(problem) -> Scenario
        Built-in scenarios; the first is the default.
    contact : GroundContact, optional
        Ground contact with its own states (after the muscles'); its forces add to the
        generalised forces of :meth:`joint_torque`.
    """

    name: str
    description: str
    skeleton: PlanarChain
    actuators: tuple[Actuator, ...]
    passive_torque: Callable | None = None
    coordinate_bounds: tuple[tuple[float, float], ...] = ()
    scenarios: dict = field(default_factory=dict, compare=False, hash=False)
    contact: GroundContact | None = None

    # -- layout ---------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return self.skeleton.n_dof

    @property
    def n_muscles(self) -> int:
        return len(self.actuators)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return self.skeleton.joint_names

    @property
    def coordinate_kinds(self) -> tuple[str, ...]:
        """``"rotation"`` (rad; reported in deg) or ``"translation"`` (m; reported in mm) of
        each coordinate: a slide joint's is a translation."""
        joints = getattr(self.skeleton, "independent_joints", None)
        if joints is None and isinstance(self.skeleton, RigidBodyTree):
            joints = self.skeleton.joints
        if joints is None:
            return ("rotation",) * self.n_dof
        return tuple("translation" if getattr(j, "kind", "hinge") == "slide" else "rotation" for j in joints)

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return tuple(a.muscle.name for a in self.actuators)

    @property
    def state_names(self) -> tuple[str, ...]:
        names = [f"q_{c}" for c in self.coordinate_names] + [f"qd_{c}" for c in self.coordinate_names]
        for a in self.actuators:
            names += [f"{a.muscle.name}.{s}" for s in a.muscle.state_names]
        if self.contact is not None:
            names += list(self.contact.state_names)
        return tuple(names)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def control_names(self) -> tuple[str, ...]:
        return tuple(f"{m}.excitation" for m in self.muscle_names)

    def muscle_state_slices(self) -> list[slice]:
        out, i = [], 2 * self.n_dof
        for a in self.actuators:
            k = len(a.muscle.state_names)
            out.append(slice(i, i + k))
            i += k
        return out

    @property
    def contact_slice(self) -> slice:
        """Where the contact states are in x (empty without contact)."""
        n = 0 if self.contact is None else self.contact.n_states
        return slice(self.n_states - n, self.n_states)

    # -- shared symbolic pieces -----------------------------------------------------
    def split(self, x):
        """(q, qd, [muscle states ...]) views of a state vector."""
        n = self.n_dof
        return x[:n], x[n:2 * n], [x[s] for s in self.muscle_state_slices()]

    @cached_property
    def _kinematics(self) -> ca.Function:
        """SX Function (q, qd) -> (lengths, velocities, R, passive torque), built once."""
        q, qd = ca.SX.sym("q", self.n_dof), ca.SX.sym("qd", self.n_dof)
        lengths, velocities, arms = [], [], []
        for a in self.actuators:
            d = path_derivatives(a.path, q, self.n_dof, hessian=False)
            lengths.append(d.length)
            velocities.append(d.velocity(qd))
            col = ca.SX(self.n_dof, 1)
            for c, r in zip(d.coordinates, d.arms):
                col[c] = r
            arms.append(col)
        tau_p = (ca.vertcat(*self.passive_torque(q, qd)) if self.passive_torque is not None
                 else ca.SX.zeros(self.n_dof))
        # Common subexpressions (shared scaled coordinates and their powers in polynomial
        # paths, for one) are merged once here, for every form built on these expressions.
        out = ca.cse([ca.vertcat(*lengths), ca.vertcat(*velocities), ca.horzcat(*arms), tau_p])
        return ca.Function(f"{self.name}_kinematics", [q, qd], out,
                           ["q", "qd"], ["lengths", "velocities", "moment_arms", "passive_torque"])

    def path_kinematics(self, q, qd):
        """Path lengths (m), velocities (m/s) and moment-arm matrix R (n_dof x n_muscles, m).

        Works on SX or MX arguments (the expressions are built once, on SX symbols)."""
        L, V, R, _ = self._kinematics(q, qd)
        return [L[i] for i in range(self.n_muscles)], [V[i] for i in range(self.n_muscles)], R

    def joint_torque(self, x):
        """Total generalised force from muscles and passive elements, N m (n_dof,)."""
        q, qd, ms = self.split(x)
        lengths, velocities, R = self.path_kinematics(q, qd)
        forces = ca.vertcat(*[a.muscle.force(as_list(s), L, v)
                              for a, s, L, v in zip(self.actuators, ms, lengths, velocities)])
        tau = R @ forces + self._kinematics(q, qd)[3]
        if self.contact is not None:
            tau = tau + self.contact.generalized_force(self.skeleton, q, x[self.contact_slice])
        return tau

    # -- states ---------------------------------------------------------------------
    def initial_state(self, coordinates: Sequence[float], velocities: Sequence[float] | None = None,
                      activation: float | Sequence[float] = 0.0) -> np.ndarray:
        """A state with the given coordinates and the muscles in equilibrium at zero velocity.

        Parameters
        ----------
        coordinates : sequence of float, rad, shape (n_dof,)
        velocities : sequence of float, rad/s, shape (n_dof,), default zeros
        activation : float or sequence of float in [0, 1]
            Per-muscle activation (or calcium level for the Spägele model).
        """
        q = np.asarray(coordinates, dtype=float).reshape(-1)
        if q.shape != (self.n_dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{self.name}: coordinates must be {self.n_dof} finite numbers "
                             f"{self.coordinate_names}, got {coordinates!r}.")
        qd = np.zeros(self.n_dof) if velocities is None else np.asarray(velocities, float).reshape(-1)
        if qd.shape != (self.n_dof,) or not np.all(np.isfinite(qd)):
            raise ValueError(f"{self.name}: velocities must be {self.n_dof} finite numbers, got "
                             f"{velocities!r}.")
        acts = np.broadcast_to(np.asarray(activation, float), (self.n_muscles,))
        lengths_f = self._length_function
        L = np.asarray(lengths_f(q)).reshape(-1)
        states = [q, qd]
        for a, act, Li in zip(self.actuators, acts, L):
            states.append(np.asarray(a.muscle.equilibrium_states(float(act), float(Li)), float))
        if self.contact is not None:
            states.append(np.asarray(self.contact.rest_states(self.skeleton, q), float))
        return np.concatenate(states)

    @property
    def _length_function(self):
        k = self._kinematics
        return lambda q: k(q, np.zeros(self.n_dof))[0]

    def scenario(self, name: str | None = None) -> Scenario:
        """A built-in scenario by name (the default one if ``name`` is None).

        ``<scenario>_const<e>`` is that scenario with every excitation held at e from the
        start (``mskbench simulate --excitation e``; :func:`~formulations.model.scenario.constant_variant`).
        """
        if not self.scenarios:
            raise ValueError(f"problem {self.name!r} defines no scenarios")
        if name is None:
            name = next(iter(self.scenarios))
        base, level = split_constant(name)
        if base not in self.scenarios:
            raise ValueError(f"unknown scenario {name!r} for problem {self.name!r}; valid: "
                             f"{', '.join(self.scenarios)}")
        scenario = self.scenarios[base](self)
        return scenario if level is None else constant_variant(scenario, level, self.n_muscles)

    def ramp_scenario(self, name: str, coordinates, *, levels: dict, baseline: float, ramp_end: float, hold_end: float, duration: float,
                      description: str) -> Scenario:
        """Paper 000's test shape: excitations of ``active`` muscles ramp from ``baseline`` to
        ``level`` by ``ramp_end``, hold to ``hold_end``, switch back to ``baseline``, run to
        ``duration``; the others stay at ``baseline``. Starts at rest with muscles in
        equilibrium at the baseline activation."""
        low = [baseline] * self.n_muscles
        high = [levels.get(i, baseline) for i in range(self.n_muscles)]
        times = (0.0, ramp_end, hold_end, hold_end + 1e-3, duration)
        schedule = ExcitationSchedule(times=times, values=(tuple(low), tuple(high), tuple(high),
                                                           tuple(low), tuple(low)))
        x0 = self.initial_state(coordinates, activation=baseline)
        return Scenario(name=name, description=description, duration=duration,
                        initial_state=tuple(float(v) for v in x0), excitation=schedule)


def as_list(s):
    """The elements of a CasADi column ``s`` as a list."""
    return [s[i] for i in range(s.shape[0])]
