"""What every MuJoCo form offers the MuJoCo integrators and the compiled step loop.

Three forms are MuJoCo models: a built-in problem's (:mod:`formulations.mujoco.builtin`), an
imported MJCF problem's (:mod:`formulations.mujoco.imported`) and a user's own file as it is
(``mskbench validate --mjcf``, :mod:`bench.validate.mjcf`). All are a
:class:`MuJoCoModelForm`: MuJoCo's ``model`` and ``data`` plus the map between the
problem's state vector and MuJoCo's (qpos, qvel, act), and the callbacks that supply our
muscles' forces where the form has any.

The contract (what :mod:`bench.methods.mujoco` and ``mujoco_loop.c`` rely on):

1. class data and attributes: ``kind = "mujoco"``, ``variant``, ``name``, ``model``,
   ``data``, ``n_states``, ``n_controls``, ``angle_indices``, ``excitation_actuators``
   (the actuator whose ``ctrl`` is each excitation) and ``act_slots`` (where each of
   MuJoCo's ``act`` sits in the state vector);
2. ``state(template)`` / ``set_state(x)``: read and write MuJoCo's data in the state
   layout (``template`` supplies states MuJoCo does not carry);
3. ``set_excitation(u)``; ``start_state(x0)``, the state a run starts from (default: x0);
4. ``install(backend)``: set this form's callbacks (global to MuJoCo in a process) for
   ``"vm"`` (Python) or ``"compiled"`` (C); :meth:`uninstall` clears them;
5. ``inner_failures()`` and ``inner_failures_address()``: the count of unconverged inner
   solves the callbacks reported (0 and NULL where there are none); ``kernels()``: the
   compiled kernels the callbacks call (:data:`formulations.kernels.library.NO_KERNELS` if none).
"""

from __future__ import annotations

import mujoco
import numpy as np

#: The MuJoCo form's variants: our muscles through callbacks (``matched``) or MuJoCo's own
#: ``<muscle>`` actuators (``native``).
VARIANTS = ("matched", "native")


#: The form whose callbacks MuJoCo holds now (its id; None: none). MuJoCo's callbacks are
#: global: a form that goes while they are set would leave MuJoCo calling into freed memory
#: at its next model compilation or step (a segmentation fault), so a form clears them when
#: it is collected while it holds them (:meth:`MuJoCoModelForm.__del__`).
_HOLDER = {"id": None}


class MuJoCoModelForm:
    """Base of the MuJoCo forms (see the module docstring for the contract)."""

    kind = "mujoco"

    def _hold_callbacks(self) -> None:
        """Record that this form's callbacks are the ones installed (each ``install`` calls it)."""
        _HOLDER["id"] = id(self)

    def __del__(self):
        if _HOLDER["id"] == id(self):
            _HOLDER["id"] = None
            try:
                MuJoCoModelForm.uninstall()
            except Exception:  # noqa: BLE001 - at interpreter exit mujoco may be gone already
                pass

    def state(self, template=None) -> np.ndarray:
        raise NotImplementedError

    def set_state(self, x) -> None:
        raise NotImplementedError

    def install(self, backend: str = "vm") -> None:
        raise NotImplementedError

    def inner_failures(self) -> int:
        return 0

    def inner_failures_address(self) -> int:
        return 0

    def kernels(self):
        raise NotImplementedError

    def set_excitation(self, u) -> None:
        self.data.ctrl[list(self.excitation_actuators)] = u

    def start_state(self, x0) -> np.ndarray:
        """The state a run starts from: x0 itself (a form whose muscles see other path
        lengths than the explicit and implicit forms balances them here)."""
        return np.array(x0, float)

    @staticmethod
    def uninstall() -> None:
        """Clear every callback a MuJoCo form may set (they are global to the process)."""
        _HOLDER["id"] = None
        mujoco.set_mjcb_act_dyn(None)
        mujoco.set_mjcb_act_bias(None)
        mujoco.set_mjcb_passive(None)
