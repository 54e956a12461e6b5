"""A model release against the last one: ``validate --mjcf NEW.xml --against OLD.xml``.

The same battery (:func:`bench.validate.mjcf.validate_mjcf`) runs on both models; the
comparison (:func:`compare_mjcf`) puts them side by side:

- **verdicts** that changed (a check that passed and now fails is worse; one that failed
  and now passes is better);
- **paths**: every muscle's length and moment arms at the same postures (the old model's
  sampled configurations, joint by joint by name) in both models; a muscle whose length or
  a moment arm moved by more than :data:`PATH_MM` is listed (a change, for the releaser to
  confirm, not a verdict);
- **structure** (:func:`structure_changes`): bodies, joints, geoms, sites, tendons and
  actuators added or removed (by name, and the counts), masses and inertias changed, sites
  moved (in their body's frame, by name and distance), and tendon and actuator parameters
  changed (length ranges, spring lengths, gains) — what a release changed, listed beside
  what it did to the paths;
- **integrators**, per scenario and MuJoCo integrator: the max stable step, the
  recommended timestep and the CPU per simulated second there; a smaller max stable or
  recommended step is worse. Cost is judged as ``mskbench compare`` judges a timing: both
  models timed again at the same recommended step, interleaved, :data:`COST_REPEATS`
  samples of at least :data:`COST_SAMPLE_S` each a side, worse only when the ratio of the
  medians exceeds :data:`COST_FACTOR` **and** the rank test separates the samples
  (:func:`cost_changes`); the battery's single timings (under 2 ms on small models) are
  shown, never judged;
- the shipped timestep and integrator, where they changed.

The release is worse (exit 1) when any judged item is. ``validate --osim NEW.osim
--against OLD.osim`` (:func:`compare_osim`) does the same for an OpenSim model with the same
trial: verdicts, and every muscle's length and moment arms at the trial's IK postures
(OpenSim's own, from the battery's muscle kinematics).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..results.compare import mann_whitney_p
from .mjcf import (_lengths_and_moments, _muscles, _name, _scalar_joints, default_scenarios, sample_configurations,
                   simulate)

#: A muscle length or moment arm moved by more than this (mm) between releases is listed.
PATH_MM = 1.0
#: CPU per simulated second this many times the last release's, at the same recommended
#: step (with separated samples), is worse.
COST_FACTOR = 1.5
#: Timing samples a model, and the least CPU time of each (s; a short run is repeated
#: within a sample until it lasts that long, as asv does).
COST_REPEATS, COST_SAMPLE_S = 7, 0.02
#: The rank test's level (as ``mskbench compare``'s default).
COST_ALPHA = 0.05
#: A mass (relative), inertia (relative) or site position (mm) that moved by more than this
#: is listed.
MASS_REL, SITE_MM = 1e-6, 1e-3


def _names(model, kind, n) -> dict:
    return {(_name(model, kind, i) or f"#{i}"): i for i in range(n)}


def structure_changes(mo, mn) -> list[str]:
    """What differs in the structure of two MjModels, element by element by name (module
    docstring)."""
    O = mujoco.mjtObj
    out = []
    kinds = (("bodies", O.mjOBJ_BODY, "nbody"), ("joints", O.mjOBJ_JOINT, "njnt"), ("geoms", O.mjOBJ_GEOM, "ngeom"),
             ("sites", O.mjOBJ_SITE, "nsite"), ("tendons", O.mjOBJ_TENDON, "ntendon"),
             ("actuators", O.mjOBJ_ACTUATOR, "nu"), ("equalities", O.mjOBJ_EQUALITY, "neq"))
    names = {}
    for label, kind, count in kinds:
        a, b = _names(mo, kind, getattr(mo, count)), _names(mn, kind, getattr(mn, count))
        names[label] = (a, b)
        gone = [k for k in a if k not in b and not k.startswith("#")]
        added = [k for k in b if k not in a and not k.startswith("#")]
        if getattr(mo, count) != getattr(mn, count):
            out.append(f"{label}: {getattr(mo, count)} -> {getattr(mn, count)}")
        for word, items in (("removed", gone), ("added", added)):
            if items:
                out.append(f"{label} {word}: {', '.join(items[:12])}" + (f" and {len(items) - 12} more"
                                                                          if len(items) > 12 else ""))

    def shared(label):
        a, b = names[label]
        return [(k, a[k], b[k]) for k in a if k in b and not k.startswith("#")]

    for k, i, j in shared("bodies"):
        mi, mj = float(mo.body_mass[i]), float(mn.body_mass[j])
        if abs(mj - mi) > MASS_REL * max(abs(mi), 1e-12):
            out.append(f"body {k}: mass {mi:.6g} -> {mj:.6g} kg")
        Ii, Ij = np.asarray(mo.body_inertia[i]), np.asarray(mn.body_inertia[j])
        if np.abs(Ij - Ii).max() > MASS_REL * max(np.abs(Ii).max(), 1e-12):
            out.append(f"body {k}: inertia {np.array2string(Ii, precision=4)} -> {np.array2string(Ij, precision=4)} "
                       f"kg m^2")
    for k, i, j in shared("joints"):
        a, b = np.asarray(mo.jnt_range[i]), np.asarray(mn.jnt_range[j])
        if bool(mo.jnt_limited[i]) != bool(mn.jnt_limited[j]) or np.abs(b - a).max() > 1e-9:
            out.append(f"joint {k}: range {a[0]:.6g} to {a[1]:.6g} -> {b[0]:.6g} to {b[1]:.6g}"
                       + ("" if bool(mo.jnt_limited[i]) == bool(mn.jnt_limited[j]) else
                          f" (limited {bool(mo.jnt_limited[i])} -> {bool(mn.jnt_limited[j])})"))
    for k, i, j in shared("sites"):
        moved = 1e3 * float(np.linalg.norm(np.asarray(mn.site_pos[j]) - np.asarray(mo.site_pos[i])))
        bo, bn = _name(mo, O.mjOBJ_BODY, int(mo.site_bodyid[i])), _name(mn, O.mjOBJ_BODY, int(mn.site_bodyid[j]))
        if bo != bn:
            out.append(f"site {k}: moved from body {bo} to body {bn}")
        elif moved > SITE_MM:
            out.append(f"site {k}: moved by {moved:.3g} mm in body {bo}")
    for k, i, j in shared("tendons"):
        for field, label, scale, unit in (("tendon_lengthspring", "spring length", 1e3, "mm"),
                                          ("tendon_range", "range", 1e3, "mm"),
                                          ("tendon_stiffness", "stiffness", 1.0, "N/m"),
                                          ("tendon_damping", "damping", 1.0, "N s/m")):
            a, b = np.atleast_1d(getattr(mo, field)[i]), np.atleast_1d(getattr(mn, field)[j])
            if np.abs(b - a).max() > 1e-9 * max(np.abs(a).max(), 1.0):
                out.append(f"tendon {k}: {label} {np.array2string(scale * a, precision=4)} -> "
                           f"{np.array2string(scale * b, precision=4)} {unit}")
    for k, i, j in shared("actuators"):
        for field, label in (("actuator_lengthrange", "lengthrange (m)"), ("actuator_gainprm", "gains"),
                             ("actuator_biasprm", "bias"), ("actuator_dynprm", "dynamics")):
            a, b = np.asarray(getattr(mo, field)[i]), np.asarray(getattr(mn, field)[j])
            if np.abs(b - a).max() > 1e-9 * max(np.abs(a).max(), 1.0):
                changed = [f"[{n}] {x:.6g} -> {y:.6g}" for n, (x, y) in enumerate(zip(a, b))
                           if abs(y - x) > 1e-9 * max(abs(x), 1.0)]
                out.append(f"actuator {k}: {label} " + ", ".join(changed[:6]))
    return out


def _cost_samples(form, method, scenario, step, number) -> float:
    cpu = sim = 0.0
    for _ in range(number):
        res = simulate(form, method, scenario, step, time_limit=120.0)
        if not res.n_steps:
            return math.nan
        cpu, sim = cpu + res.cpu_s, sim + res.n_steps * step
    return cpu / sim


def cost_changes(old_form, new_form, old: dict, new: dict) -> tuple[list, list]:
    """(worse, lines): per scenario and integrator with the same recommended step in both
    releases, the CPU per simulated second of both models timed again there, interleaved
    (module docstring); a scenario of a file (not rebuilt here) is shown, not judged."""
    scenarios = {sc.name: sc for sc in default_scenarios(old_form)}
    new_scenarios = {sc.name: sc for sc in default_scenarios(new_form)}

    def table(res):
        return {(s["scenario"], s["method"]): s for s in res.get("summary", [])}

    before, after = table(old), table(new)
    worse, lines = [], []
    for key in sorted(set(before) & set(after)):
        b, a = before[key], after[key]
        h = b.get("recommended_timestep_s")
        if not h or h != a.get("recommended_timestep_s") or key[0] not in scenarios or key[0] not in new_scenarios:
            continue
        first = [_cost_samples(f, key[1], sc, h, 1) for f, sc in ((old_form, scenarios[key[0]]),
                                                                 (new_form, new_scenarios[key[0]]))]
        if not all(math.isfinite(c) and c > 0 for c in first):
            continue
        duration = scenarios[key[0]].duration
        numbers = [max(1, math.ceil(COST_SAMPLE_S / (c * duration))) for c in first]
        bs, cs = [], []
        for _ in range(COST_REPEATS):
            bs.append(_cost_samples(old_form, key[1], scenarios[key[0]], h, numbers[0]))
            cs.append(_cost_samples(new_form, key[1], new_scenarios[key[0]], h, numbers[1]))
        mb, mc = float(np.median(bs)), float(np.median(cs))
        ratio = mc / mb
        p = mann_whitney_p(cs, bs, ratio > 1)
        line = (f"{key[0]} / {key[1]}: cost at {h:g} s {mb:.3g} -> {mc:.3g} CPU s per simulated s "
                f"({ratio:.2f}x; p = {p:.2g}, {COST_REPEATS} samples a side)")
        lines.append(line)
        if ratio > COST_FACTOR and p <= COST_ALPHA:
            worse.append(f"{key[0]} / {key[1]}: cost {ratio:.2f}x at the same recommended step {h:g} s "
                         f"(p = {p:.2g}, {COST_REPEATS} interleaved samples a side)")
    return worse, lines


def _key(c) -> tuple:
    return (c.group, c.check, c.subject)


def verdict_changes(old: dict, new: dict) -> tuple[list, list]:
    """(worse, better): lines of checks whose verdict changed between the two results."""
    before = {_key(c): c for c in old["checks"]}
    after = {_key(c): c for c in new["checks"]}
    worse, better = [], []
    for k in sorted(set(before) | set(after)):
        b, a = before.get(k), after.get(k)
        bv, av = (c.verdict if c is not None else "absent" for c in (b, a))
        if bv == av:
            continue
        line = f"{k[0]}: {k[2]}: {k[1]}: {bv} -> {av}" + (f" ({a.detail[:160]})" if a is not None and a.detail else "")
        (worse if bv == "pass" and av != "pass" else better if av == "pass" else worse).append(line)
    return worse, better


def path_changes(old_form, new_form, limit_mm: float = PATH_MM) -> list[str]:
    """Muscles (by name) whose length or a moment arm (about a joint, by name) differs by
    more than ``limit_mm`` between the two models at the old model's sampled postures."""
    mo, mn = old_form.model, new_form.model
    do, dn = mujoco.MjData(mo), mujoco.MjData(mn)
    joints_o = {_name(mo, mujoco.mjtObj.mjOBJ_JOINT, j): (qa, da) for j, qa, da in _scalar_joints(mo)}
    joints_n = {_name(mn, mujoco.mjtObj.mjOBJ_JOINT, j): (qa, da) for j, qa, da in _scalar_joints(mn)}
    shared = [j for j in joints_o if j in joints_n]
    muscles_o = {_name(mo, mujoco.mjtObj.mjOBJ_ACTUATOR, i): i for i in _muscles(mo)}
    muscles_n = {_name(mn, mujoco.mjtObj.mjOBJ_ACTUATOR, i): i for i in _muscles(mn)}
    names = [m for m in muscles_o if m in muscles_n]
    worst_len = {m: (0.0, -1) for m in names}
    worst_arm = {m: (0.0, "") for m in names}
    for k, q in enumerate(sample_configurations(old_form)):
        qn = np.array(new_form.start_qpos, float)
        for j in shared:
            qn[joints_n[j][0]] = q[joints_o[j][0]]
        Lo, Ro = _lengths_and_moments(mo, do, q)
        Ln, Rn = _lengths_and_moments(mn, dn, qn)
        for m in names:
            io, i_n = muscles_o[m], muscles_n[m]
            d = abs(Ln[i_n] - Lo[io])
            if d > worst_len[m][0]:
                worst_len[m] = (d, k)
            for j in shared:
                dr = abs(Rn[i_n, joints_n[j][1]] - Ro[io, joints_o[j][1]])
                if dr > worst_arm[m][0]:
                    worst_arm[m] = (dr, j)
    out = []
    for m in names:
        dl, dr = 1e3 * worst_len[m][0], 1e3 * worst_arm[m][0]
        if dl > limit_mm or dr > limit_mm:
            out.append(f"{m}: length moved by up to {dl:.3g} mm, moment arm by up to {dr:.3g} mm"
                       + (f" (about {worst_arm[m][1]})" if dr > limit_mm else ""))
    gone = sorted(set(muscles_o) - set(muscles_n))
    added = sorted(set(muscles_n) - set(muscles_o))
    if gone:
        out.append(f"muscles removed: {', '.join(gone)}")
    if added:
        out.append(f"muscles added: {', '.join(added)}")
    return out


def integrator_changes(old: dict, new: dict) -> tuple[list, list]:
    """(worse, lines): per scenario and integrator, the max stable step, recommended
    timestep and cost there, old -> new."""
    def table(res):
        return {(s["scenario"], s["method"]): s for s in res.get("summary", [])}

    before, after = table(old), table(new)
    worse, lines = [], []
    for k in sorted(set(before) | set(after)):
        b, a = before.get(k), after.get(k)
        if b is None or a is None:
            continue
        parts, bad = [], []
        for field, label in (("max_stable_step_s", "max stable step"), ("recommended_timestep_s", "recommended")):
            bv, av = b.get(field), a.get(field)
            parts.append(f"{label} {bv if bv is not None else 'none'} -> {av if av is not None else 'none'} s")
            if (bv or 0.0) > (av or 0.0) * (1 + 1e-12):
                bad.append(f"{label} {bv} -> {av} s")
        bc, ac = b.get("cpu_s_per_sim_s_at_recommended"), a.get("cpu_s_per_sim_s_at_recommended")
        if bc and ac:  # single timings of the battery: shown, judged by cost_changes
            parts.append(f"cost {bc:.3g} -> {ac:.3g} CPU s per simulated s (one run each)")
        line = f"{k[0]} / {k[1]}: " + ", ".join(parts)
        lines.append(line)
        if bad:
            worse.append(f"{k[0]} / {k[1]}: " + "; ".join(bad))
    return worse, lines


def compare_mjcf(old: dict, new: dict, old_form, new_form) -> dict:
    """The side-by-side of two ``validate_mjcf`` results (module docstring)."""
    v_worse, v_better = verdict_changes(old, new)
    i_worse, i_lines = integrator_changes(old, new)
    c_worse, c_lines = cost_changes(old_form, new_form, old, new)
    structure = structure_changes(old_form.model, new_form.model)
    paths = path_changes(old_form, new_form)
    shipped = []
    for attr, label in (("shipped_timestep", "timestep"), ("shipped_integrator", "integrator")):
        a, b = getattr(old_form, attr), getattr(new_form, attr)
        if a != b:
            shipped.append(f"shipped {label} {a} -> {b}")
    worse = v_worse + i_worse + c_worse
    lines = [f"release {new_form.name} against {old_form.name}: "
             + ("WORSE" if worse else "not worse") + f" ({len(worse)} worse, {len(v_better)} better, "
             f"{len(structure)} structural changes, {len(paths)} path changes)"]
    lines += [f"  worse: {w}" for w in worse] + [f"  better: {b}" for b in v_better]
    lines += [f"  structure: {s}" for s in structure]
    lines += [f"  path: {p}" for p in paths] + [f"  {s}" for s in shipped]
    lines += [f"  integrator: {line}" for line in i_lines] + [f"  cost: {line}" for line in c_lines]
    return {"worse": worse, "better": v_better, "structure": structure, "paths": paths, "integrators": i_lines,
            "costs": c_lines, "shipped": shipped, "lines": lines}


def osim_path_changes(old: dict, new: dict, limit_mm: float = PATH_MM) -> list[str]:
    """Muscles (by name) whose musculotendon length or a moment arm (about a coordinate, by
    name) differs by more than ``limit_mm`` at the trial's postures (the same IK frames)."""
    po, pn = old["paths"], new["paths"]
    if len(po["time"]) != len(pn["time"]) or not np.allclose(po["time"], pn["time"]):
        return ["the two batteries read different trial frames: paths not compared"]
    out = []
    for m in po["muscles"]:
        if m not in pn["muscles"]:
            continue
        io, i_n = po["muscles"].index(m), pn["muscles"].index(m)
        dl = 1e3 * float(np.max(np.abs(np.asarray(pn["mtu_length"])[i_n] - np.asarray(po["mtu_length"])[io])))
        dr, about = 0.0, ""
        for c in po["coordinates"]:
            if c in pn["coordinates"]:
                d = 1e3 * float(np.max(np.abs(np.asarray(pn["moment_arm"])[i_n, pn["coordinates"].index(c)]
                                              - np.asarray(po["moment_arm"])[io, po["coordinates"].index(c)])))
                if d > dr:
                    dr, about = d, c
        if dl > limit_mm or dr > limit_mm:
            out.append(f"{m}: length moved by up to {dl:.3g} mm, moment arm by up to {dr:.3g} mm"
                       + (f" (about {about})" if dr > limit_mm else ""))
    for label, names in (("removed", set(po["muscles"]) - set(pn["muscles"])),
                         ("added", set(pn["muscles"]) - set(po["muscles"]))):
        if names:
            out.append(f"muscles {label}: {', '.join(sorted(names))}")
    return out


def compare_osim(old: dict, new: dict) -> dict:
    """The side-by-side of two ``validate_osim`` results on the same trial."""
    worse, better = verdict_changes(old, new)
    paths = osim_path_changes(old, new)
    lines = [f"release {new['name']} against {old['name']}: " + ("WORSE" if worse else "not worse")
             + f" ({len(worse)} worse, {len(better)} better, {len(paths)} path changes)"]
    lines += [f"  worse: {w}" for w in worse] + [f"  better: {b}" for b in better]
    lines += [f"  path: {p}" for p in paths]
    return {"worse": worse, "better": better, "paths": paths, "lines": lines}
