"""``das3``: paper 000's own shoulder-arm model, DAS3 (11 DOF, 138 muscle elements, 298
states), built from the DAS3 project's files (dasproject/DAS3, Apache-2.0, commit
d6f2ff0; needs ``--data``: ``<data>/das3/``).

- Skeleton: ``das3.osim`` read once by OpenSim in its own process
  (:mod:`formulations.opensim.skeleton`): thorax fixed, the clavicle, scapula, humerus,
  ulna, radius and hand on eleven CustomJoint rotations (SC_y/z/x, AC_y/z/x, GH_y/z/yy,
  EL_x, PS_y), each a hinge; the equations are the tree's recursive Newton-Euler in
  CasADi (checked against OpenSim's mass matrix and inverse dynamics by the tests).
- Muscle paths, a choice of path set (:data:`PATH_SETS`, one problem each,
  :data:`VARIANTS`): ``das3`` on ``build/tmp/musclepoly.txt``, the polynomials paper 000
  used (DAS3 commit d6f2ff0, 2022): per element, L = sum_k c_k prod_j q_j^e_kj over the
  coordinates between its origin and insertion (found as ``das3_readosim.m`` finds them:
  walking the joints from the insertion's body to the origin's, sorted by coordinate);
  moment arms -dL/dq. An independent check found that file fitted to a 14-coordinate model
  that is not in the repository (OpenSim on das3.osim differs from it by 10 mm median, and
  its serratus anterior elements have no constant term, so their tendons sit slack).
  ``das3_2019`` reads ``build/tmp/musclepoly_2019.txt`` (commit 6a928f3), fitted to das3.osim
  itself, in the same format; ``das3_osim`` fits the OpenSim import's surrogates to
  das3.osim's own paths (:func:`osim_path_fits`; das3.osim declares
  Schutte1993Muscle_Deprecated, while DAS3's dynamics use the template's muscle, so every
  variant keeps that muscle).
- Muscles: :class:`~formulations.muscles.das3_muscle.DAS3Muscle` with the parameters
  ``das3_readosim.m`` reads (F_max, L_ceopt, tendon slack, pennation, V_max, Tact =
  1/(activation1 + activation2), Tdeact = 1/activation2, PEEslack = the passive curve's
  fourth x).
- Passive forces as ``das3_mex_template.c`` and ``das3.al`` apply them: joint moments
  -K1 (q - mid-range) - B qd, plus K2 times the square of the excursion beyond a limit
  (K1 = 1 N m/rad, K2 = 5000 N m/rad^2, B = 1 N m s/rad); the conoid ligament (80 kN/m,
  17.4 mm, eps 1 mm; origin on the clavicle, insertion on the scapula) with force
  -K (s + sqrt(s^2 + eps^2)) / 2 along the ligament; scapulothoracic contact of the
  scapula's TS and AI points with the thorax ellipsoid (the thorax's WrapEllipsoid:
  centre and radii from the model; k = 20 kN/m, eps = 0.01): F = sum ((P - C) / A)^2 - 1,
  force -k P_i (Ax^2 + Ay^2 + Az^2) / A_i^2 * (F - sqrt(F^2 + eps^2)) / 2 on each point, P
  relative to the thorax's centre of mass as ``das3.al`` writes it (the ellipsoid's
  centre is that centre of mass in DAS3). Their generalised forces are J^T F by virtual
  work.

Scenarios (paper 000, section 5): ``paper000`` starts from the passive equilibrium f(x,
0, 0) = 0 (arm hanging); every element's excitation ramps to 1 by 0.2 s, holds to 2.0 s,
switches off (over 1 ms) and the run goes on to 4.0 s. ``paper000_short`` is its first
0.3 s (the tests' version).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from ..support.cache import cache_directory, check_cache_root
from ..forms.equilibrium import static_equilibrium
from ..support.external import DATA_ENV, DataUnavailable
from ..forms.builders import build_implicit
from ..muscles.das3_muscle import DAS3Muscle
from ..opensim.skeleton import read_opensim_model, station, tree_from_opensim
from ..model.paths import PolynomialPath
from ..model.problem import Actuator, MusclePath, Problem, as_list
from ..model.scenario import ExcitationSchedule, Scenario

#: das3_mex_template.c, Initialize: joint moment parameters (the template's values).
K1, K2, B_JOINT = 1.0, 5000.0, 1.0
#: das3_readosim.m: conoid ligament and scapulothoracic contact.
CONOID = {"eps": 0.001, "stiffness": 80000.0, "length": 0.0174,
          "origin": ("clavicle_r", (0.1365, 0.0206, 0.0136)),
          "insertion": ("scapula_r", (-0.0536, -0.0009, -0.0266))}
CONTACT = {"eps": 0.01, "stiffness": 2e4, "TS": ("scapula_r", (-0.1274, -0.0228, -0.0346)),
           "AI": ("scapula_r", (-0.1257, -0.1223, -0.0275)), "ellipsoid_body": "thorax"}
#: Paper 000's experiment: ramp to full excitation by 0.2 s, hold to 2.0 s, off, run to 4.0 s.
EXPERIMENT = {"ramp_end": 0.2, "hold_end": 2.0, "duration": 4.0, "short_duration": 0.3}

SUMMARY = "paper 000's shoulder-arm model DAS3: 11 DOF, 138 muscle elements, 298 states"
#: Scenario name -> duration (s), known without the data.
SCENARIOS = {"paper000": EXPERIMENT["duration"], "paper000_short": EXPERIMENT["short_duration"]}

FILES = {"model": "das3.osim", "paths": "build/tmp/musclepoly.txt"}
#: The problem's path sets (issue 41, item 6): name -> (file in das3/ or None, what it is).
PATH_SETS = {
    "2022": ("build/tmp/musclepoly.txt",
             "musclepoly.txt (DAS3 commit d6f2ff0, 2022), the polynomials paper 000's model runs on: fitted to "
             "path data of a 14-coordinate model that is not in the DAS3 repository"),
    "2019": ("build/tmp/musclepoly_2019.txt",
             "musclepoly_2019.txt (DAS3 commit 6a928f3, 2019), fitted to das3.osim itself"),
    "osim": (None, "mskbench's own fit to das3.osim's paths (the OpenSim import's fitter: OpenSim's lengths and "
                   "moment arms, wrapping included, over the coordinate ranges)"),
}
#: The das3 problems by name: each its path set (the muscles, skeleton and passive forces the same).
VARIANTS = {"das3": "2022", "das3_2019": "2019", "das3_osim": "osim"}
#: The modules this problem is built by (a run's components, beside this one).
COMPONENTS = ("mskbench.formulations.muscles.das3_muscle", "mskbench.formulations.opensim.skeleton",
              "mskbench.formulations.opensim.model_worker", "mskbench.formulations.skeletons.tree")


def _files(paths: str) -> list[str]:
    """The files (in das3/) a path set's problem is read from."""
    if paths not in PATH_SETS:
        raise ValueError(f"das3: unknown path set {paths!r}; path sets: {', '.join(PATH_SETS)}")
    return [FILES["model"]] + ([PATH_SETS[paths][0]] if PATH_SETS[paths][0] else [])


def data_files(data_dir: str | None = None, paths: str = "2022") -> list[Path]:
    """The data files the problem is read from (a run's components)."""
    root = das3_dir(data_dir, paths)
    return [root / f for f in _files(paths)]


def das3_dir(data_dir: str | None = None, paths: str = "2022") -> Path:
    """``<data>/das3`` with the files the problem reads; :class:`DataUnavailable` otherwise."""
    data_dir = data_dir or os.environ.get(DATA_ENV)
    files = _files(paths)
    if not data_dir:
        raise DataUnavailable(f"das3 needs the DAS3 project's files: pass --data DIR (or set {DATA_ENV}) "
                              f"with {' and '.join('das3/' + f for f in files)} (github.com/dasproject/DAS3)")
    root = Path(data_dir) / "das3"
    missing = [str(root / f) for f in files if not (root / f).is_file()]
    if missing:
        raise DataUnavailable(f"das3: {', '.join(missing)} missing; --data/{DATA_ENV} must hold the "
                              f"DAS3 project's das3/ folder")
    return root


def fixname(name: str) -> str:
    """DAS3's short muscle names (``das3_readosim.m``, ``fixname``): underscores dropped,
    leading non-letters moved to the end (digits) or dropped, then letters of
    '-uaeiostlrnhd' removed in turn while longer than 15 characters."""
    out = name.replace("_", "")
    while out and not out[0].isalpha():
        out = out[1:] + out[0] if out[0].isdigit() else out[1:]
    for letter in "-uaeiostlrnhd":
        if len(out) <= 15:
            break
        out = out.replace(letter, "")
    return out


def read_muscle_polynomials(path) -> dict:
    """name -> (exponents (n_terms, n_dof) int array, coefficients (n_terms,)) of a
    ``musclepoly.txt`` (blocks: name; ``parameters N``; a comment; N rows of exponents
    then the coefficient). Errors name the file and line."""
    lines = Path(path).read_text().splitlines()
    out, i = {}, 0
    while i < len(lines):
        name = lines[i].strip()
        if not name:
            i += 1
            continue
        m = re.match(r"parameters\s+(\d+)$", lines[i + 1].strip()) if i + 1 < len(lines) else None
        if m is None:
            raise ValueError(f"{path}: line {i + 2}: expected 'parameters N' after muscle {name!r}")
        n = int(m.group(1))
        rows = []
        for k in range(n):
            fields = lines[i + 3 + k].split()
            try:
                rows.append([float(v) for v in fields])
            except (ValueError, IndexError):
                raise ValueError(f"{path}: line {i + 4 + k}: expected exponents and a coefficient, got "
                                 f"{lines[i + 3 + k]!r}") from None
        widths = {len(r) for r in rows}
        if len(widths) != 1:
            raise ValueError(f"{path}: muscle {name!r}: rows have different lengths {sorted(widths)}")
        arr = np.array(rows)
        out[name] = (arr[:, :-1].astype(int), arr[:, -1])
        i += 3 + n
    return out


def muscle_dofs(reply: dict, muscle: dict) -> list[int]:
    """Indices of the coordinates between a muscle's origin and insertion, sorted
    (``das3_readosim.m``: walk from the later body in the body set to the earlier one)."""
    order = [b["name"] for b in reply["bodies"]]
    parent_joint = {j["child"]: j for j in reply["joints"]}
    coords = [c["name"] for c in reply["coordinates"]]
    lo, hi = sorted((order.index(muscle["origin_body"]), order.index(muscle["insertion_body"])))
    dofs, here = [], order[hi]
    while here != order[lo]:
        j = parent_joint.get(here)
        if j is None:
            raise ValueError(f"muscle {muscle['name']!r}: body {order[lo]!r} is not an ancestor of "
                             f"{order[hi]!r}")
        dofs += [coords.index(c) for c in j["coordinates"]]
        here = j["parent"]
    return sorted(dofs)


def _polynomial(exponents, coefficients, dofs) -> PolynomialPath:
    """A musclepoly.txt path: the polynomial in the (unscaled) coordinates ``dofs``."""
    return PolynomialPath(tuple(dofs), tuple(tuple(int(p) for p in e) for e in exponents),
                          tuple(float(c) for c in coefficients))


def das3_muscle(m: dict) -> DAS3Muscle:
    """One element's muscle model from the worker's reply (module docstring)."""
    a1, a2 = m["activation1"], m["activation2"]
    return DAS3Muscle(name=m["name"], fmax=m["max_isometric_force"], lceopt=m["optimal_fiber_length"],
                      lslack=m["tendon_slack_length"], pennopt=m["pennation_angle"],
                      vmax=m["max_contraction_velocity"], tact=1.0 / (a1 + a2), tdeact=1.0 / a2,
                      peeslack=m["passive_force_length_x"][3])


def das3_muscles(reply: dict, polynomials: dict):
    """(muscle models, their path polynomials (exponents, coefficients, dofs))."""
    muscles, paths = [], []
    for m in reply["muscles"]:
        key = m["name"] if m["name"] in polynomials else fixname(m["name"])
        if key not in polynomials:
            raise ValueError(f"no polynomial path for muscle {m['name']!r} (looked for {m['name']!r} and "
                             f"{fixname(m['name'])!r}) in musclepoly.txt; DAS3 builds it with "
                             f"das3_polynomials.m")
        dofs = muscle_dofs(reply, m)
        e, c = polynomials[key]
        if e.shape[1] != len(dofs):
            raise ValueError(f"muscle {m['name']!r}: musclepoly.txt has {e.shape[1]} exponents per term but "
                             f"the muscle crosses {len(dofs)} coordinates")
        muscles.append(das3_muscle(m))
        paths.append((e, c, dofs))
    return muscles, paths


def _world_point(tree, frames, R, p, body, point):
    k = [b.name for b in tree.bodies].index(body)
    return p[k] + R[k] @ ca.DM(station(frames, body, point))


def passive_forces(tree, frames, reply, q, qd):
    """Joint moments, conoid and scapulothoracic contact as generalised forces (n_dof,),
    and the pieces by name (for the checks)."""
    ranges = [c["range"] for c in reply["coordinates"]]
    mom = []
    for i, (lo, hi) in enumerate(ranges):
        m = -K1 * (q[i] - 0.5 * (lo + hi)) - B_JOINT * qd[i]
        m = m + ca.if_else(lo - q[i] > 0, K2 * (lo - q[i]) ** 2, 0)
        m = m - ca.if_else(q[i] - hi > 0, K2 * (q[i] - hi) ** 2, 0)
        mom.append(m)
    R, p = tree.poses(q)
    # conoid ligament (das3.al): force on the insertion -K s+ u, on the origin +K s+ u
    pO = _world_point(tree, frames, R, p, *CONOID["origin"])
    pI = _world_point(tree, frames, R, p, *CONOID["insertion"])
    loi = ca.norm_2(pI - pO)
    stretch = loi - CONOID["length"]
    s_pos = 0.5 * (stretch + ca.sqrt(stretch ** 2 + CONOID["eps"] ** 2))
    q_conoid = -CONOID["stiffness"] * s_pos * ca.jacobian(loi, q).T
    # scapulothoracic contact (das3.al): TS and AI against the thorax ellipsoid
    body = CONTACT["ellipsoid_body"]
    wrap = next(w for w in reply["wrap_objects"] if w["body"] == body and w["class"] == "WrapEllipsoid")
    th = [b.name for b in tree.bodies].index(body)
    com = np.asarray(next(b for b in reply["bodies"] if b["name"] == body)["mass_center"], float)
    A = np.asarray(wrap["dimensions"], float)
    centre = np.asarray(wrap["translation"], float) - com  # relative to the thorax's centre of mass
    origin = p[th] + R[th] @ ca.DM(station(frames, body, com))
    q_contact, gaps = 0, []
    for point in ("TS", "AI"):
        pw = _world_point(tree, frames, R, p, *CONTACT[point])
        P = R[th].T @ (pw - origin)  # thorax axes, from its centre of mass
        F = sum(((P[i] - centre[i]) / A[i]) ** 2 for i in range(3)) - 1
        f_minus = 0.5 * (F - ca.sqrt(F ** 2 + CONTACT["eps"] ** 2))
        f_local = ca.vertcat(*[-CONTACT["stiffness"] * P[i] * float(np.sum(A ** 2)) / A[i] ** 2 * f_minus
                               for i in range(3)])
        q_contact = q_contact + ca.jacobian(pw, q).T @ (R[th] @ f_local)
        gaps.append(F)
    total = ca.vertcat(*mom) + q_conoid + q_contact
    return total, {"joint_moments": ca.vertcat(*mom), "conoid": q_conoid, "contact": q_contact,
                   "conoid_length": loi, "contact_gaps": ca.vertcat(*gaps)}


def read_das3(data_dir: str | None = None, samples: int = 0, seed: int = 0, postures=(),
              spread: float = 0.25) -> dict:
    """The OpenSim worker's reply for DAS3 (structure; ``samples`` random states, or the
    given ``postures``, with OpenSim's dynamics, path lengths and the conoid and contact
    stations in ground), cached."""
    root = das3_dir(data_dir)
    stations = [CONOID["origin"], CONOID["insertion"], CONTACT["TS"], CONTACT["AI"]]
    return read_opensim_model(root / FILES["model"], samples=samples, seed=seed, stations=stations,
                              postures=postures, spread=spread)


def osim_path_fits(root: Path, tree) -> tuple:
    """The OpenSim import's path surrogates fitted to das3.osim's own paths over the
    coordinate ranges (:func:`~formulations.osim_import.paths.fit_opensim_paths`), cached
    with the import's fits (a second build fits nothing)."""
    from types import SimpleNamespace

    from ..mjcf_import.fit_cache import load_fits, store_fits  # deferred: only this path set fits
    from ..osim_import.importer import OsimImportOptions  # deferred: as above
    from ..osim_import.paths import fit_opensim_paths  # deferred: as above
    from ..skeletons.coupled import CoupledTree  # deferred: as above

    model = root / FILES["model"]
    options = OsimImportOptions().fitting
    key = hashlib.sha256(model.read_bytes() + json.dumps(
        {"das3_paths": "osim", "joints": list(tree.joint_names), "options": repr(options)}).encode()).hexdigest()
    fits = load_fits(key)
    if fits is None:
        fits = fit_opensim_paths(str(model), SimpleNamespace(tree=CoupledTree(tree)), options)
        store_fits(key, fits)
    return fits


def build(data_dir: str | None = None, paths: str = "2022") -> Problem:
    """The das3 problem on path set ``paths`` (:data:`PATH_SETS`; module docstring);
    :class:`DataUnavailable` without the files."""
    root = das3_dir(data_dir, paths)
    reply = read_das3(data_dir)
    tree, frames = tree_from_opensim(reply)
    name = next(k for k, v in VARIANTS.items() if v == paths)
    if PATH_SETS[paths][0] is not None:
        muscles, polys = das3_muscles(reply, read_muscle_polynomials(root / PATH_SETS[paths][0]))
        actuators = tuple(Actuator(muscle=m, path=MusclePath.from_polynomial(_polynomial(*pth)))
                          for m, pth in zip(muscles, polys))
    else:
        fits = osim_path_fits(root, tree)
        names = [m["name"] for m in reply["muscles"]]
        if [f.muscle for f in fits] != names:
            raise RuntimeError(f"das3: the path fits name other muscles than das3.osim's ({len(fits)} against "
                               f"{len(names)}); clear the import cache and build again")
        actuators = tuple(Actuator(muscle=das3_muscle(m), path=MusclePath.from_polynomial(f.polynomial))
                          for m, f in zip(reply["muscles"], fits))
    q, qd = ca.SX.sym("q", tree.n_dof), ca.SX.sym("qd", tree.n_dof)
    total, _ = passive_forces(tree, frames, reply, q, qd)
    passive = ca.Function("das3_passive", [q, qd], [total])
    bounds = tuple(tuple(c["range"]) for c in reply["coordinates"])
    problem = Problem(
        name=name,
        description=("DAS3 shoulder and arm (paper 000's model; dasproject/DAS3): 11 rotations on "
                     "the thorax, 138 muscle elements on polynomial paths, conoid ligament and "
                     f"scapulothoracic contact; paths: {PATH_SETS[paths][1]}"),
        skeleton=tree, actuators=actuators,
        passive_torque=lambda qq, qqd: as_list(passive(qq, qqd)),  # one call, not one per entry
        coordinate_bounds=bounds)
    defaults = np.array([c["default"] for c in reply["coordinates"]])
    return replace(problem, scenarios={
        "paper000": lambda p: experiment(p, defaults, EXPERIMENT["duration"]),
        "paper000_short": lambda p: experiment(p, defaults, EXPERIMENT["short_duration"]),
    })


def build_2019(data_dir: str | None = None) -> Problem:
    """``das3_2019``: das3 on musclepoly_2019.txt."""
    return build(data_dir, "2019")


def build_osim(data_dir: str | None = None) -> Problem:
    """``das3_osim``: das3 on the OpenSim import's fit to das3.osim's paths."""
    return build(data_dir, "osim")


@lru_cache(maxsize=4)
def _rest(problem: Problem, guess: tuple) -> tuple:
    """The passive equilibrium from ``guess``, solved once and kept on disk: a dense solve's
    last bits differ between processes (threaded BLAS), and the certified reference's cache
    key holds the initial state exactly, so every process must start from the same bits."""
    implicit = build_implicit(problem)
    key = hashlib.sha256(implicit.residual.serialize().encode()
                         + np.asarray(guess, float).tobytes()).hexdigest()[:20]
    path = cache_directory("das3") / f"equilibrium-{key}.json"
    try:
        kept = json.loads(path.read_text())
        if len(kept["x"]) == len(guess) and all(math.isfinite(v) for v in kept["x"]):
            return tuple(kept["x"]), kept["method"]
    except (OSError, ValueError, KeyError, TypeError):  # none yet, or damaged: solved again
        pass
    x_eq, info = static_equilibrium(implicit, np.asarray(guess))
    if not info["converged"]:
        raise RuntimeError(f"das3: the passive equilibrium f(x, 0, 0) = 0 was not found ({info['method']}, "
                           f"max |f| = {info['residual']:.2e})")
    out = {"x": [float(v) for v in x_eq], "method": info["method"]}
    check_cache_root()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(out))
    os.replace(tmp, path)
    return tuple(out["x"]), out["method"]


def beyond_ranges(problem: Problem, x) -> dict:
    """{coordinate: how far state ``x`` lies beyond its range, deg} for the coordinates
    outside their OpenSim ranges."""
    out = {}
    for c, (lo, hi), v in zip(problem.coordinate_names, problem.coordinate_bounds, x[:problem.n_dof]):
        if v < lo or v > hi:
            out[c] = math.degrees(lo - v if v < lo else v - hi)
    return out


def experiment(problem: Problem, defaults, duration: float) -> Scenario:
    """Paper 000's test from the passive equilibrium (see module docstring). The equilibrium
    lies outside some coordinates' ranges (SC_z, SC_x, AC_y, AC_z on the 2022 paths, by up
    to 3.6 deg), held there by the joints' limit moments (K2 beyond a limit) against gravity,
    the muscles' passive forces and the contact: a start inside the ranges would not be at
    rest, and paper 000 starts from rest, so the test starts there; the scenario's
    description names them, and the path polynomials extrapolate that far."""
    guess = problem.initial_state(defaults, activation=0.0)
    x_eq, method = _rest(problem, tuple(float(v) for v in guess))
    outside = beyond_ranges(problem, x_eq)
    n = problem.n_muscles
    e = EXPERIMENT
    times = (0.0, e["ramp_end"], e["hold_end"], e["hold_end"] + 1e-3, e["duration"])
    low, high = (0.0,) * n, (1.0,) * n
    schedule = ExcitationSchedule(times=times, values=(low, high, high, low, low))
    return Scenario(name="paper000" if duration == e["duration"] else "paper000_short",
                    description=(f"paper 000: all {n} elements ramp to full excitation by 0.2 s, "
                                 f"hold to 2.0 s, off; {duration:g} s from the passive equilibrium "
                                 f"({method})"
                                 + (f"; at rest outside the coordinate ranges, held by the joint-limit "
                                    f"moments: " + ", ".join(f"{c} by {v:.2f} deg" for c, v in outside.items())
                                    if outside else "")),
                    duration=duration, initial_state=x_eq, excitation=schedule)


def opensim_checks(problem: Problem, reply: dict) -> dict:
    """Our skeleton and paths against OpenSim's at the reply's sample states.

    Returns ``mass_matrix_rel`` and ``inverse_dynamics_rel`` (max over samples of
    max |ours - OpenSim| / max |OpenSim|), ``body_origin_m`` and ``station_m`` (largest
    distance between our and OpenSim's body origins and conoid/contact stations), and
    ``path_rms_m`` / ``path_max_m``: per muscle element, the RMS and largest difference
    between its polynomial path length and OpenSim's path (wrapping included)."""
    tree = problem.skeleton
    n = tree.n_dof
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    R, p = tree.poses(q)
    frames = tree_from_opensim(reply)[1]
    stations = [CONOID["origin"], CONOID["insertion"], CONTACT["TS"], CONTACT["AI"]]
    f = ca.Function("das3_checks", [q, qd, qdd],
                    [tree.mass_matrix(q), tree.inverse_dynamics(q, qd, qdd), ca.horzcat(*p),
                     ca.horzcat(*[_world_point(tree, frames, R, p, b, pt) for b, pt in stations]),
                     ca.vertcat(*[a.path.length(q) for a in problem.actuators])])
    names = [b.name for b in tree.bodies]
    m_rel, id_rel, origin, where, dl = [], [], [], [], []
    for s in reply["samples"]:
        M, ID, P, S, L = (np.asarray(v) for v in f(s["q"], s["qd"], s["qdd"]))
        Mo, IDo = np.asarray(s["mass_matrix"]), np.asarray(s["inverse_dynamics"])
        m_rel.append(np.abs(M - Mo).max() / np.abs(Mo).max())
        id_rel.append(np.abs(ID.ravel() - IDo).max() / np.abs(IDo).max())
        origin.append(max(np.abs(P[:, names.index(b)] - np.asarray(X)[:3, 3]).max()
                          for b, X in s["body_transforms"].items() if b in names))
        if s["stations"]:
            where.append(np.abs(S.T - np.asarray(s["stations"])).max())
        dl.append(L.ravel() - np.asarray(s["muscle_lengths"]))
    dl = np.asarray(dl)
    return {"mass_matrix_rel": float(max(m_rel)), "inverse_dynamics_rel": float(max(id_rel)),
            "body_origin_m": float(max(origin)), "station_m": float(max(where)) if where else float("nan"),
            "path_rms_m": dict(zip(problem.muscle_names, np.sqrt(np.mean(dl ** 2, axis=0)).tolist())),
            "path_max_m": dict(zip(problem.muscle_names, np.abs(dl).max(axis=0).tolist())),
            "samples": len(reply["samples"])}
