"""The linear solver of the implicit methods: a choice by name, or the measured fastest.

Linear solvers (``linear_solver``):

- ``dense``: scipy's ``lu_factor``/``lu_solve`` (LAPACK getrf/getrs), the same routines
  the compiled driver calls through ``scipy.linalg.cython_lapack``, so both backends
  factorise identically;
- ``sparse``: scipy's SuperLU (``splu``) here; CasADi's sparse QR in the compiled driver;
- ``schur``: block elimination of the muscle states, then of the coordinates, and a dense
  LU of the n_dof x n_dof system left in the velocities (:mod:`bench.methods.schur`; a
  problem's implicit form only).

``auto`` is a measured choice, not a rule of size: the scaling study found no size at which
sparse QR starts to beat dense LU (faster on the chain family from 20 states and on
myolegs at 188, slower on myohand at 124, whose QR factors fill 5.6 times G's non-zeros),
and block elimination is faster than both wherever a problem's form has its structure
(chain_n16_m4, 152 states: 7.5 us against 448 dense and 211 sparse). So for each implicit
form, ``auto`` times one factorisation plus one solve of the iteration matrix at the
scenario's initial state with each solver that applies
(:func:`measured_linear_solver`, medians of :data:`CHOICE_REPEATS` samples) and takes the
faster. On the compiled backend the choice and its timings are stored beside the form's
kernel library (``<library>.linsol.json``), so every worker and every later run on this
machine uses the same solver for the same kernels; on the VM it is measured once per
process. Without a form (:func:`resolve_linear_solver` called with a size only) ``auto``
falls back to dense up to :data:`DENSE_MAX_STATES` states.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from mskbench.formulations.kernels.library import KernelUnavailable, form_kernels
from mskbench.formulations.support.notices import notice

from . import overhead

LINEAR_SOLVERS = ("auto", "dense", "sparse", "schur")
#: The solvers ``auto`` measures.
MEASURED_SOLVERS = ("dense", "sparse", "schur")
#: ``auto`` without a form to measure: dense LU up to this many states. Every run of the
#: suite passes a form, so this fallback only serves callers that know a size alone.
DENSE_MAX_STATES = 60
#: Samples per solver behind a measured ``auto`` choice.
CHOICE_REPEATS = 5

_CHOICES: dict = {}


def resolve_linear_solver(linear_solver: str | None, n_or_form, scenario=None, backend: str = "compiled") -> str:
    """``dense`` or ``sparse``. ``auto``/None: measured on the implicit form ``n_or_form``
    at ``scenario``'s initial state (:func:`measured_linear_solver`), or by size when
    given a number of states."""
    if linear_solver in (None, "auto"):
        if isinstance(n_or_form, (int, np.integer)) or scenario is None:
            n = n_or_form if isinstance(n_or_form, (int, np.integer)) else n_or_form.n_states
            return "dense" if n <= DENSE_MAX_STATES else "sparse"
        return measured_linear_solver(n_or_form, scenario, backend)["choice"]
    if linear_solver not in LINEAR_SOLVERS:
        raise ValueError(f"unknown linear solver {linear_solver!r}; valid: {', '.join(LINEAR_SOLVERS)}")
    return linear_solver


def _bad_choice(path: str, form) -> str | None:
    """Why the stored choice at ``path`` cannot be used for ``form`` (None: it can)."""
    try:
        with open(path) as fh:
            got = json.load(fh)
    except (OSError, ValueError) as exc:
        return f"unreadable ({exc})"
    if not isinstance(got, dict):
        return f"holds {type(got).__name__} {str(got)[:40]!r}, not a choice"
    if got.get("choice") not in MEASURED_SOLVERS:
        return f"its choice {got.get('choice')!r} is not one of {', '.join(MEASURED_SOLVERS)}"
    for k in MEASURED_SOLVERS:
        v = got.get(f"{k}_s", "missing")
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0):
            return f"its timing {k}_s is {v!r}"
    if got.get(f"{got['choice']}_s") is None:
        return f"its choice {got['choice']!r} has no timing"
    if got.get("n_states") != form.n_states:
        return f"it is for {got.get('n_states')!r} states, the form has {form.n_states}"
    return None


def measured_linear_solver(form, scenario, backend: str = "compiled") -> dict:
    """The fastest of :data:`MEASURED_SOLVERS` on ``form``'s iteration matrix.

    Returns ``{"choice", "dense_s", "sparse_s", "schur_s", "stored"}``: the CPU seconds of
    one factorisation plus one solve with each (median of :data:`CHOICE_REPEATS` samples;
    None where a solver does not apply, with a ``note`` saying why) and where the choice
    is kept (the JSON beside the kernel library, or None on the VM)."""
    path = None
    if backend == "compiled":
        try:
            path = f"{form_kernels(form).library.path}.linsol.json"
        except KernelUnavailable:
            backend = "vm"
    key = path or (id(form), backend)
    if key in _CHOICES:
        return _CHOICES[key]
    if path and os.path.exists(path):
        why = _bad_choice(path, form)
        if why is None:
            with open(path) as fh:
                _CHOICES[key] = dict(json.load(fh), stored=path)
            return _CHOICES[key]
        notice(f"linear-solver choice {path}: {why}; measured again")
    cost, notes = {}, {}
    for solver in MEASURED_SOLVERS:
        try:
            c = overhead.kernel_costs(form, scenario, backend, linear_solver=solver, repeats=CHOICE_REPEATS)
        except (AttributeError, KeyError, RuntimeError, ValueError) as exc:
            # a library without the sparse QR (1-state forms), a form without the
            # structure block elimination needs (a user's expressions)
            if solver == "dense":
                raise
            cost[solver], notes[solver] = math.inf, f"{solver} unavailable: {exc}"
            continue
        cost[solver] = c["factorizations"] + c["linear_solves"]
    got = {"choice": min(cost, key=cost.get), "n_states": int(form.n_states), "scenario": scenario.name}
    got.update({f"{k}_s": (v if math.isfinite(v) else None) for k, v in cost.items()})
    if notes:
        got["note"] = "; ".join(notes.values())
    if path:
        tmp = f"{path}.{os.getpid()}.tmp"
        try:
            with open(tmp, "w") as fh:
                json.dump(got, fh)
            os.replace(tmp, path)  # atomic: two workers measuring at once both leave a whole file
        except OSError:
            path = None
    _CHOICES[key] = dict(got, stored=path)
    return _CHOICES[key]
