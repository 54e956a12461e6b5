"""A model release against the last one: ``validate --mjcf NEW.xml --against OLD.xml``.

The same battery (:func:`bench.validate.mjcf.validate_mjcf`) runs on both models; the
comparison (:func:`compare_mjcf`) puts them side by side:

- **verdicts** that changed (a check that passed and now fails is worse; one that failed
  and now passes is better);
- **paths**: every muscle's length and moment arms at the same postures (the old model's
  sampled configurations, joint by joint by name) in both models; a muscle whose length or
  a moment arm moved by more than :data:`PATH_MM` is listed (a change, for the releaser to
  confirm, not a verdict);
- **integrators**, per scenario and MuJoCo integrator: the max stable step, the
  recommended timestep and the CPU per simulated second there; a smaller max stable or
  recommended step is worse, as is a cost :data:`COST_FACTOR` times higher at the same
  recommended step;
- the shipped timestep and integrator, where they changed.

The release is worse (exit 1) when any judged item is. ``validate --osim NEW.osim
--against OLD.osim`` (:func:`compare_osim`) does the same for an OpenSim model with the same
trial: verdicts, and every muscle's length and moment arms at the trial's IK postures
(OpenSim's own, from the battery's muscle kinematics).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .mjcf import _lengths_and_moments, _muscles, _name, _scalar_joints, sample_configurations

#: A muscle length or moment arm moved by more than this (mm) between releases is listed.
PATH_MM = 1.0
#: CPU per simulated second this many times the last release's, at the same recommended step, is worse.
COST_FACTOR = 1.5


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
        if bc and ac:
            parts.append(f"cost {bc:.3g} -> {ac:.3g} CPU s per simulated s")
            if b.get("recommended_timestep_s") == a.get("recommended_timestep_s") and ac > COST_FACTOR * bc:
                bad.append(f"cost {ac / bc:.2f}x at the same recommended step")
        line = f"{k[0]} / {k[1]}: " + ", ".join(parts)
        lines.append(line)
        if bad:
            worse.append(f"{k[0]} / {k[1]}: " + "; ".join(bad))
    return worse, lines


def compare_mjcf(old: dict, new: dict, old_form, new_form) -> dict:
    """The side-by-side of two ``validate_mjcf`` results (module docstring)."""
    v_worse, v_better = verdict_changes(old, new)
    i_worse, i_lines = integrator_changes(old, new)
    paths = path_changes(old_form, new_form)
    shipped = []
    for attr, label in (("shipped_timestep", "timestep"), ("shipped_integrator", "integrator")):
        a, b = getattr(old_form, attr), getattr(new_form, attr)
        if a != b:
            shipped.append(f"shipped {label} {a} -> {b}")
    worse = v_worse + i_worse
    lines = [f"release {new_form.name} against {old_form.name}: "
             + ("WORSE" if worse else "not worse") + f" ({len(worse)} worse, {len(v_better)} better, "
             f"{len(paths)} path changes)"]
    lines += [f"  worse: {w}" for w in worse] + [f"  better: {b}" for b in v_better]
    lines += [f"  path: {p}" for p in paths] + [f"  {s}" for s in shipped]
    lines += [f"  integrator: {line}" for line in i_lines]
    return {"worse": worse, "better": v_better, "paths": paths, "integrators": i_lines, "shipped": shipped,
            "lines": lines}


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
