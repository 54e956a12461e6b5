"""MuJoCo's own integrators stepping a MuJoCo form (``mj_step``).

The excitation is held at u(t) over each step (MuJoCo's ``ctrl`` is constant within
``mj_step``). Divergence is read from MuJoCo's ``mjWARN_BADQACC``/``BADQPOS``/``BADQVEL``
warnings (MuJoCo then resets the state silently rather than producing NaNs). A step whose
muscle callbacks report an unconverged inner solve is ``inner_not_converged``.

Solver state: none beyond MuJoCo's own ``mjData``; ``init`` resets it to the form's
``start_state(x0)`` (every MuJoCo form has one: x0 itself, or for an imported model's
matched variant x0 with its fibers balanced on MuJoCo's exact path lengths).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .base import FixedStepMethod, StepResult


class MuJoCoIntegrator(FixedStepMethod):
    """One of MuJoCo's integrators (``mj_integrator``: an ``mjtIntegrator`` name)."""

    form_kind = "mujoco"
    family = "mujoco"
    mj_integrator: str = ""

    def init(self, t0, x0, excitation):
        """Reset MuJoCo's data to x0 (the form's callbacks are installed by the driver)."""
        f = self.form
        f.model.opt.integrator = getattr(mujoco.mjtIntegrator, self.mj_integrator)
        mujoco.mj_resetData(f.model, f.data)
        # the form's own start from x0 (an imported model's matched variant puts its fibers
        # in equilibrium on MuJoCo's exact path lengths)
        x0 = f.start_state(x0)
        f.set_state(x0)
        f.data.time = t0
        W = mujoco.mjtWarning
        self._warn = [int(w) for w in (W.mjWARN_BADQACC, W.mjWARN_BADQPOS, W.mjWARN_BADQVEL)]
        return x0, StepResult()

    def _step_impl(self, t, x, h, excitation, template, counters):
        f = self.form
        f.model.opt.timestep = h
        f.set_excitation(excitation(t))
        before = [f.data.warning[w].number for w in self._warn]
        failures = f.inner_failures()
        mujoco.mj_step(f.model, f.data)
        counters.mj_steps += 1
        if [f.data.warning[w].number for w in self._warn] != before:
            return np.full(f.n_states, np.nan), template, "unstable"
        x_next = f.state(template)
        status = "inner_not_converged" if f.inner_failures() != failures else "ok"
        return x_next, x_next, status


class MuJoCoEuler(MuJoCoIntegrator):
    """MuJoCo's semi-implicit Euler."""

    name, order, mj_integrator = "mujoco_euler", 1, "mjINT_EULER"
    description = "MuJoCo semi-implicit Euler"


class MuJoCoImplicitFast(MuJoCoIntegrator):
    """MuJoCo's implicitfast: implicit in joint damping and actuator forces only."""

    name, order, mj_integrator = "mujoco_implicitfast", 1, "mjINT_IMPLICITFAST"
    description = "MuJoCo implicitfast (implicit in joint damping and actuator forces only)"


class MuJoCoImplicit(MuJoCoIntegrator):
    """MuJoCo's implicit integrator (also the Coriolis terms)."""

    name, order, mj_integrator = "mujoco_implicit", 1, "mjINT_IMPLICIT"
    description = "MuJoCo implicit (also Coriolis terms)"


class MuJoCoRK4(MuJoCoIntegrator):
    """MuJoCo's RK4 (its actuator states advance by Euler: first order with muscles)."""

    name, order, mj_integrator = "mujoco_rk4", 4, "mjINT_RK4"
    description = "MuJoCo RK4 (actuator states by Euler)"


if hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):  # newer MuJoCo releases only
    class MuJoCoDiscrete(MuJoCoIntegrator):
        """MuJoCo's discrete-time integrator."""

        name, order, mj_integrator = "mujoco_discrete", 1, "mjINT_DISCRETE"
        description = "MuJoCo discrete-time integrator"
