"""Compare two runs of a suite case by case and metric by metric; find regressions.

Rules (each case x metric of the candidate against the baseline):

- a case's version is its definition (:mod:`bench.results.versioning`: what its code
  defines, not its comments): cases whose version differs are ``redefined`` (listed, not
  judged); every other case present in both runs is judged, whatever code changed between
  them (the method, the kernels, the drivers, the harness, the dependencies: the code
  under test). The note of each verdict names what differs between the two runs (the
  files of the code the case ran, the commit, dependency and compiler versions); the
  summary says how many cases were judged, and when none could be it says so (the
  comparison's verdict is then INCONCLUSIVE, exit 3: :mod:`bench.results.verdict`);
- machines (:func:`same_machine`) match by the name given them (``--machine``,
  ``MSKBENCH_MACHINE``) or else by their hardware (not the hostname: a CI runner gets a
  new one per job). Accuracy, statuses and flags are judged across machines; timings
  only on one (``incomparable`` otherwise);
- status: ok in the baseline and unstable / not_converged / failed / timeout in the
  candidate is a ``regression`` (metric ``status``); the reverse is ``improved``;
- pass/fail flags (``stable``, ``converged``, ``certified``): 1 -> 0 is a regression;
- accuracy metrics (errors, mesh accuracy, robustness, costate errors, ...): lower is
  better; a rise beyond ``rtol`` (default 1e-3, plus 1e-12 absolute) is a regression;
- stability steps (``max_stable_step_s``, ``step_for_0p1deg_s``, ``step_for_1deg_s``): a
  fall is a regression;
- results that must not move (``objective``, ``tf_s``): a change beyond 1e-6 relative is a
  regression (``changed``), unless the solve did not converge in either run (its status is
  judged; where a solve stopped at an iteration or time limit is not a result);
- verdicts of checks (``verdict``: 1 pass, 0 inconclusive, -1 fail): a fall is a regression;
- everything else (sizes, iteration counts) is informational.

Timings are judged as asv judges them (asv's ``statistics.is_different`` and ``compare``):
a timing is a regression only when **both** its ratio (candidate median / baseline median)
exceeds the factor **and** the two sets of samples differ by a rank test:

- *samples*: every timing the runs store with its raw samples (``cpu_s_per_step`` of every
  fixed-step case: at least 3 samples of at least 20 ms each; solve times of studies run
  with repeats) is tested with a one-sided Mann-Whitney U test (exact for small samples) in the direction of
  the change; different when p <= ``alpha`` (default 0.05: with 3 samples a side, the
  samples must not overlap at all). The p-value is reported as the change's confidence;
- *factor*: ``threshold`` (default 1.5), raised to the **noise floor** learned from
  history: the largest ratio between two of the timing's earlier values judged clean
  (same case version, same machine, up to :data:`HISTORY_RUNS` earlier runs of the suite,
  at least :data:`HISTORY_MIN` clean values; a value more than the threshold above the
  clean ones before it is a regression and teaches no floor, :func:`clean_floor`). A
  timing that has moved that much with its code unchanged is not flagged for moving that
  much again;
- *calibration*: each sample of a fixed-step case's ``cpu_s_per_step`` is taken beside
  one sample of fixed workloads (:mod:`bench.sweeps.calibration`); both runs' samples are
  divided by the interpreted workload's before the test, so a machine slower for
  everything is not a slower method. Where any calibration moved by more than
  :data:`DISTURBED` (or the run's, for timings without one), the correction is not
  trusted: a timing that moved is ``disturbed``, not judged, unless even its uncorrected
  change exceeds the threshold times the disturbance (:func:`_disturbed_verdict`); the
  summary says so and the comparison's verdict is INCONCLUSIVE;
- a timing measured once per run (no samples) cannot be tested: it is judged against the
  noise floor alone once history gives it one, and against :data:`SINGLE_FACTOR` until
  then;
- totals under ``min_time_s`` (0.05 s) are too short to judge, and so is the step time
  of a fixed-step case timed once in a total that short (a run that diverged after a few
  steps: 13 steps in 60-140 us moved by 1.7x with nothing changed); timings derived from
  another stored one (real-time factors, CPU per simulated second, a fixed-step case's
  total ``cpu_s``, kernel time per step) are informational: their source is judged. So
  are a solve's ``wall_s`` and function-evaluation time beside its repeated ``cpu_s``,
  and the per-call kernel costs of a ``.../kernels`` case (measured once a run while
  other workers compile; the step times that call them are judged).
  Higher-is-better rates (speed-up) invert. Micro-benchmarks (pytest-benchmark medians
  over many rounds) are judged by the factor unless they carry samples.

The thresholds were set from unchanged reruns of the quick suite on the 2-core CI machine
(docs/regressions.md and its results pages).
"""

from __future__ import annotations

import json
import math
import statistics
from dataclasses import dataclass, field

import pandas as pd

FLAGS = {"stable", "converged", "certified"}
STEPS = {"max_stable_step_s", "step_for_0p1deg_s", "step_for_1deg_s"}
MUST_NOT_MOVE = {"objective", "tf_s"}
TIME_HIGHER_BETTER = {"speedup_ours_vs_moco"}
TIME_TOTALS = {"cpu_s", "wall_s", "cpu_s_function_evals", "solver_duration_s"}
#: Timings computed from another stored timing: informational (the source is judged).
DERIVED_TIMINGS = {"realtime_factor", "realtime_factor_at_max_stable", "cpu_per_sim_s_at_0p1deg",
                   "cpu_per_sim_s_at_1deg", "kernel_s_per_step", "cpu_s_per_iteration"}
#: Build and compile times depend on caches (a kernel or compiled NLP found on disk
#: compiles nothing; an NLP's build_s holds its compile).
BUILD_TIMES = {"compile_s", "generate_s", "build_s"}
ACCURACY = {"rms_error_deg", "max_abs_error_deg", "ref_agreement_deg", "mesh_accuracy", "robustness",
            "costate_max_error", "sensitivity_error", "objective_error", "costate_fd_rel_diff",
            "rms_static_dynamic", "rms_excitation_diff_vs_ours", "rms_excitation_diff_vs_stored",
            "rms_controls_vs_stored", "objective_rel_diff_vs_ours", "objective_rel_diff_vs_stored", "rel_diff",
            "objective_rel_diff",
            "rms_integration_error_deg", "max_integration_error_deg",
            # translations (slide joints) in mm, and the model-form error apart (issue 28)
            "rms_translation_error_mm", "max_translation_error_mm", "ref_agreement_mm",
            "rms_integration_translation_error_mm", "max_integration_translation_error_mm",
            "rms_model_form_error_deg", "max_model_form_error_deg",
            "rms_model_form_translation_error_mm", "max_model_form_translation_error_mm"}
VERDICT_METRICS = {"verdict"}
BAD_STATUSES = {"unstable", "not_converged", "failed", "timeout"}
VERDICTS = ("regression", "improved", "changed", "redefined", "incomparable", "disturbed", "new", "missing", "same",
            "info")
#: Verdicts of rows that were not judged (a case with only these was not judged).
UNJUDGED = ("redefined", "incomparable", "disturbed", "new", "missing")
#: Earlier runs the noise floor looks back over, and how many values it needs.
HISTORY_RUNS = 10
HISTORY_MIN = 3
#: Fewest samples a side for the rank test.
MIN_SAMPLES = 3
#: The factor a timing measured once per run is judged by until history gives it a noise
#: floor: unchanged code moved by up to 1.6x between runs on the 2-core CI machine
#: (docs/results/2026-12-24-verdicts-under-load.md), so twice the time is a regression.
SINGLE_FACTOR = 2.0
#: Timings informational where their case has the one that judges the same work, with
#: at least that many samples: {timing: (the judged one, samples, why)}. A fixed-step
#: case's total is its step time times its steps; an adaptive solve's rate is its time
#: per simulated second; a solve's wall and function-evaluation times are parts of it.
JUDGED_BY = {"cpu_s": ("cpu_s_per_step", 0, "the case's total; cpu_s_per_step is judged"),
             "cpu_s_per_sim_s": ("cpu_s", 0, "derived from the solve's cpu_s, which is judged"),
             "wall_s": ("cpu_s", MIN_SAMPLES, "the solve's repeated cpu_s is judged"),
             "cpu_s_function_evals": ("cpu_s", MIN_SAMPLES, "the solve's repeated cpu_s is judged")}


def is_timing(metric: str) -> bool:
    return (metric in TIME_TOTALS or metric in TIME_HIGHER_BETTER or metric in DERIVED_TIMINGS
            or metric in BUILD_TIMES or metric.startswith("cpu_s") or metric.startswith("cpu_per_sim_s")
            or metric.startswith("kernel_s_") or metric.startswith("linear_solver_"))


@dataclass(frozen=True)
class Comparison:
    baseline: str
    candidate: str
    table: pd.DataFrame  # case_id, metric, baseline, candidate, ratio, verdict, note, p_value, floor
    settings: dict = field(default_factory=dict)

    @property
    def regressions(self) -> pd.DataFrame:
        return self.table[self.table["verdict"] == "regression"]

    @property
    def has_regression(self) -> bool:
        return bool(len(self.regressions))

    def counts(self) -> dict:
        return {v: int((self.table["verdict"] == v).sum()) for v in VERDICTS if (self.table["verdict"] == v).any()}


#: What identifies a machine when no name is given: its hardware (a CI runner gets a new
#: hostname per job, so the hostname is not part of it).
FINGERPRINT = ("cpu", "cores", "memory_bytes")


def same_machine(a: dict, b: dict) -> bool:
    """Whether two runs' ``machine`` records are one machine: by the name given to them
    (``--machine NAME`` or ``MSKBENCH_MACHINE``, as asv's ``--machine``) where either has
    one, else by the hardware fingerprint (:data:`FINGERPRINT`)."""
    if a.get("name") or b.get("name"):
        return a.get("name") == b.get("name")
    return all(a.get(k) == b.get(k) for k in FINGERPRINT)


def same_worker(a: str | None, b: str | None) -> bool:
    """Whether two rows' workers (``name|cpu|cores``; rows stored before issue 43 have the
    hostname first) are one machine: the name where both have one, and the hardware."""
    if not a or not b:
        return True
    pa, pb = a.split("|"), b.split("|")
    return pa[1:] == pb[1:] and (not pa[0] or not pb[0] or pa[0] == pb[0])


class NoBaseline(ValueError):
    """No earlier run of the candidate's suite on this machine to compare with."""


def pick_baseline(store, candidate: str) -> str:
    """The previous run of the candidate's suite on the same machine; where there is none,
    its previous run on any machine (whose accuracy and statuses are judged, its timings
    not); :class:`NoBaseline` when the suite never ran before."""
    earlier = _earlier_runs(store, candidate)
    if earlier:
        return earlier[-1]
    anywhere = _earlier_runs(store, candidate, any_machine=True)
    if anywhere:
        return anywhere[-1]
    info = store.run_info(candidate)
    raise NoBaseline(f"{store.path}: no earlier run of suite {info['suite']!r} to compare run {candidate} "
                     f"with; run the suite again, or pass --baseline RUN")


def _earlier_runs(store, candidate: str, any_machine: bool = False) -> list:
    """Runs of the candidate's suite on its machine (on any, with ``any_machine``) that
    started before it, oldest first."""
    info = store.run_info(candidate)
    runs = store.runs()  # in the order they started
    ids = list(runs["run_id"])
    runs = runs.iloc[:ids.index(candidate)]
    runs = runs[runs["suite"] == info["suite"]]
    return [r for r in runs["run_id"]
            if any_machine or same_machine(store.run_info(r)["machine"], info["machine"])]


def mann_whitney_p(candidate, baseline, slower: bool) -> float:
    """One-sided Mann-Whitney U p-value that ``candidate``'s samples are larger (``slower``)
    or smaller than ``baseline``'s: exact for small samples, the normal approximation for
    large ones (scipy's ``auto``; the exact distribution of thousands of pytest-benchmark
    rounds would not fit in memory)."""
    from scipy.stats import mannwhitneyu

    alt = "greater" if slower else "less"
    return float(mannwhitneyu(candidate, baseline, alternative=alt, method="auto").pvalue)


def _timed_too_briefly(case, bval, cval, bsam, csam, min_time_s) -> bool:
    """Whether a fixed-step case's step time was measured once (no repeated samples, as
    for a run that diverged and stopped) and in a total of under ``min_time_s`` in both
    runs."""
    key, total = (case, "cpu_s_per_step"), (case, "cpu_s")
    once = len(bsam.get(key) or []) < MIN_SAMPLES or len(csam.get(key) or []) < MIN_SAMPLES
    tb, tc = bval.get(total), cval.get(total)
    return once and tb is not None and tc is not None and max(tb, tc) < min_time_s


def _timing_verdict(metric, b, c, bs, cs, floor, threshold, alpha, min_time_s, micro):
    """(verdict, ratio, note, p_value) of a timing (see the module docstring)."""
    if b <= 0 or c <= 0:
        return "info", None, "", None
    ratio = b / c if metric in TIME_HIGHER_BETTER else c / b
    if metric in DERIVED_TIMINGS:
        return "info", ratio, "derived from a timing judged on its own", None
    if metric in BUILD_TIMES:
        return "info", ratio, "build time (depends on caches)", None
    if metric in TIME_TOTALS and max(b, c) < min_time_s:
        return "same", ratio, f"below {min_time_s:g} s", None
    factor = max(threshold, floor or 0.0)
    why = f"factor {factor:.2f}" + (f" (threshold {threshold:g}, noise floor from history {floor:.2f}x)"
                                    if floor else "")
    slower = ratio > 1
    word = f"{ratio:.2f}x slower" if slower else f"{1 / ratio:.2f}x faster"
    tested = bs is not None and cs is not None and len(bs) >= MIN_SAMPLES and len(cs) >= MIN_SAMPLES
    p = None
    if tested:
        p = mann_whitney_p(cs, bs, slower) if metric not in TIME_HIGHER_BETTER else mann_whitney_p(bs, cs, slower)
        conf = f"p = {p:.2g}, {len(bs)} vs {len(cs)} samples"
        beyond = ratio > factor if slower else ratio < 1 / factor
        if beyond and p <= alpha:
            return ("regression" if slower else "improved"), ratio, f"{word} ({conf}; {why})", p
        if beyond:
            return "same", ratio, f"{word} but the samples overlap ({conf})", p
        return "same", ratio, "", p
    if micro:  # medians over many rounds
        if ratio > threshold:
            return "regression", ratio, f"{word} (threshold {threshold:g})", None
        if ratio < 1 / threshold:
            return "improved", ratio, f"{word}", None
        return "same", ratio, "", None
    if not floor and (bs or cs):  # too few samples (a run that stopped early): wait for history
        return "info", ratio, (f"{min(len(bs or []), len(cs or []))} sample(s): judged once {HISTORY_MIN} earlier "
                               f"runs give it a noise floor"), None
    if not floor:  # measured once (no samples), no history yet: a wider factor than a sampled timing's
        factor = max(threshold, SINGLE_FACTOR)
        why = f"factor {factor:.2f} (a single measurement without a noise floor from history yet)"
    if ratio > factor:
        return "regression", ratio, f"{word} (single measurements; {why})", None
    if ratio < 1 / factor:
        return "improved", ratio, f"{word} (single measurements; {why})", None
    return "same", ratio, "", None


def _verdict(metric, b, c, rtol):
    """(verdict, ratio, note) of a metric that is not a timing."""
    if b is None and c is None:
        return "same", None, ""
    if b is None or c is None:
        return ("changed" if metric in MUST_NOT_MOVE else "info"), None, "value present in one run only"
    if metric in FLAGS:
        if b == 1 and c == 0:
            return "regression", None, f"{metric} 1 -> 0"
        if b == 0 and c == 1:
            return "improved", None, ""
        return "same", None, ""
    if metric in VERDICT_METRICS:
        if c < b:
            return "regression", None, f"check verdict {b:+g} -> {c:+g} (1 pass, 0 inconclusive, -1 fail)"
        if c > b:
            return "improved", None, ""
        return "same", None, ""
    if metric in STEPS:
        if c < b * (1 - 1e-9):
            return "regression", c / b if b else None, "smaller step"
        if c > b * (1 + 1e-9):
            return "improved", c / b if b else None, ""
        return "same", 1.0, ""
    if metric in MUST_NOT_MOVE:
        if abs(c - b) > 1e-6 * max(abs(b), 1e-12):
            return "regression", None, f"changed by {c - b:+.3g}"
        return "same", None, ""
    if metric in ACCURACY:
        if c > b * (1 + rtol) + 1e-12:
            return "regression", c / b if b else None, "larger error"
        if c < b * (1 - rtol) - 1e-12:
            return "improved", c / b if b else None, ""
        return "same", None, ""
    return ("same" if b == c else "info"), None, ""


def _values(df) -> tuple[dict, dict]:
    """{(case, metric): value} and {(case, metric): samples} of a run's rows."""
    vals, samples = {}, {}
    has_samples = "samples" in df
    for r in df.itertuples():
        vals[(r.case_id, r.metric)] = None if pd.isna(r.value) else float(r.value)
        if has_samples and isinstance(r.samples, str) and r.samples:
            try:
                samples[(r.case_id, r.metric)] = [float(v) for v in json.loads(r.samples) if v is not None]
            except (ValueError, TypeError):
                pass
    return vals, samples


def clean_floor(values: list, threshold: float) -> float | None:
    """The noise floor of one timing from its earlier values, oldest first: the largest
    ratio between two of the values judged clean, where a value is clean when it is no
    more than ``threshold`` times the median of the clean values before it (a run that
    regressed teaches no floor, so the same regression coming back is still flagged);
    None with fewer than :data:`HISTORY_MIN` clean values."""
    clean = []
    for v in values:
        if not clean or v <= threshold * statistics.median(clean):
            clean.append(v)
    return max(clean) / min(clean) if len(clean) >= HISTORY_MIN else None


def noise_floors(store, runs: list, versions: dict, threshold: float = 1.5) -> dict:
    """{(case, metric): :func:`clean_floor`} over ``runs`` (oldest first, one machine's),
    for the timings that have at least :data:`HISTORY_MIN` clean values with the case's
    current version (``versions``: {case: version}); values measured on a shared core
    (:data:`SHARE_MIN`; for a timing without shares of its own, its run's median) are
    left out."""
    seen: dict = {}
    for run in runs[-HISTORY_RUNS:]:
        df = store.results(run)
        # timings taken on a shared core teach no floor: a loaded run's spread is the load's
        shares = df.loc[df["metric"] == CPU_SHARE].set_index("case_id")["value"]
        if len(shares):
            shared = set(shares[shares < SHARE_MIN].index)
            if statistics.median(shares) < SHARE_MIN:
                shared |= set(df["case_id"]) - set(shares.index)
            df = df[~df["case_id"].isin(shared)]
        df = df[df["metric"].map(is_timing) & df["value"].notna() & (df["value"] > 0)]
        if "version" in df:
            df = df[df["case_id"].map(versions.get) == df["version"]]
        for r in df.itertuples():
            seen.setdefault((r.case_id, r.metric), []).append(float(r.value))
    floors = {k: clean_floor(v, threshold) for k, v in seen.items()}
    return {k: f for k, f in floors.items() if f is not None}


def _pair(store, baseline: str | None, candidate: str | None) -> tuple[str, str]:
    """(baseline, candidate) run ids, defaults filled, checked to be two runs of one suite
    on one machine."""
    candidate = candidate or store.latest_run()
    if candidate is None:
        raise ValueError(f"{store.path}: the store holds no runs")
    cinfo = store.run_info(candidate)
    baseline = baseline or pick_baseline(store, candidate)
    binfo = store.run_info(baseline)  # raises with the runs listed when it does not exist
    if baseline == candidate:
        raise ValueError(f"baseline and candidate are the same run ({candidate}); compare two runs "
                         f"(--baseline RUN --candidate RUN, or drop one for the defaults)")
    if binfo["suite"] != cinfo["suite"]:
        raise ValueError(f"runs {baseline} (suite {binfo['suite']!r}) and {candidate} (suite "
                         f"{cinfo['suite']!r}) ran different suites; compare runs of one suite")
    return baseline, candidate


def _components(df) -> tuple[dict, dict]:
    """({sweep (a case id without its last part) or study: {file: hash}}, {case: its study})
    from the rows that record what a sweep's cases or a study ran
    (:func:`~bench.results.versioning.sweep_components`, ``study_components``; a study's
    rows name it in ``params["study"]``)."""
    out, study_of = {}, {}
    if "params" not in df:
        return out, study_of
    for cid, params in zip(df["case_id"], df["params"]):
        if not isinstance(params, str) or ('"components"' not in params and '"study"' not in params):
            continue
        try:
            p = json.loads(params)
        except ValueError:
            continue
        if not isinstance(p, dict):
            continue
        if isinstance(p.get("study"), str):
            study_of[cid] = p["study"]
        comp = p.get("components")
        if isinstance(comp, dict):
            out[p["study"] if isinstance(p.get("study"), str) else cid.rsplit("/", 1)[0]] = comp
    return out, study_of


#: Run-level facts (``versions``) a verdict's note names where they differ.
RUN_FACTS = ("casadi", "mujoco", "numpy", "scipy", "python", "ipopt", "compiler", "git_diff")


def what_changed(case: str, runs: _Runs) -> str:
    """What differs between the baseline's and the candidate's run of ``case``: the files
    of the code it ran, then the commit and the run-level versions ('' when nothing
    recorded differs)."""
    parts = []
    sweep = runs.study_of.get(case) or case.rsplit("/", 1)[0]
    b, c = (comp.get(sweep) for comp in runs.components)
    if b is not None and c is not None:
        changed = sorted(k for k in set(b) | set(c) if b.get(k) != c.get(k))
        files = [k for k in changed if not k.startswith("model:")]
        models = [k for k in changed if k.startswith("model:")]
        if files:
            shown = ", ".join(files[:4]) + (f" and {len(files) - 4} more" if len(files) > 4 else "")
            parts.append(f"{shown} changed")
        if models:
            parts.append("model file changed (" + ", ".join(m.removeprefix("model:") for m in models) + ")")
    (bc, cc), (bv, cv) = runs.commits, runs.run_versions
    if bc != cc:
        parts.append(f"commit {str(bc)[:12]} -> {str(cc)[:12]}")
    for k in RUN_FACTS:
        if bv.get(k) != cv.get(k):
            parts.append(f"{k} {bv.get(k)} -> {cv.get(k)}")
    return "; ".join(parts)


def _workers(df) -> dict:
    """{case: the worker it ran on} of a run's rows."""
    out = {}
    for cid, params in zip(df["case_id"], df["params"]):
        if cid not in out:
            try:
                out[cid] = json.loads(params or "{}").get("worker")
            except ValueError:
                out[cid] = None
    return out


@dataclass
class _Runs:
    """The two runs' rows as the comparison reads them."""

    status: tuple          # ({case: status} of the baseline, of the candidate)
    version: tuple
    worker: tuple
    values: tuple          # ({(case, metric): value}, ...)
    samples: tuple
    micro: set
    floors: dict
    components: tuple = ({}, {})
    commits: tuple = (None, None)
    run_versions: tuple = ({}, {})
    same_machine: bool = True
    machine_ratio: float | None = None
    study_of: dict = field(default_factory=dict)
    shares: tuple | None = None

    @property
    def shares_differ(self) -> bool:
        """Whether one run's cases had a core to themselves and the other's shared it (the
        runs' median shares of a CPU, :func:`_median_shares`)."""
        s = self.shares
        return bool(s) and min(s) < SHARE_MIN and max(s) / max(min(s), 1e-9) > DISTURBED

    @classmethod
    def read(cls, B, C, floors, infos=({}, {})) -> _Runs:
        def first(df, col):
            return df.groupby("case_id")[col].first().to_dict() if col in df else {}

        (bval, bsam), (cval, csam) = _values(B), _values(C)
        (bcomp, _), (ccomp, study_of) = _components(B), _components(C)
        runs = cls((first(B, "status"), first(C, "status")), (first(B, "version"), first(C, "version")),
                   (_workers(B), _workers(C)), (bval, cval), (bsam, csam),
                   set(C.loc[C["form"] == "micro", "case_id"]), floors,
                   (bcomp, ccomp),
                   tuple(i.get("git_commit") for i in infos), tuple(i.get("versions") or {} for i in infos),
                   same_machine(infos[0].get("machine") or {}, infos[1].get("machine") or {}))
        runs.machine_ratio = _machine_ratio(runs)
        runs.study_of = study_of
        runs.shares = _median_shares(runs)
        return runs


#: The calibration's candidate/baseline ratio (or its inverse) beyond which the machine
#: was disturbed: a timing is then not judged (``disturbed``) unless it moved beyond what
#: the disturbance itself can explain (:func:`_disturbed_verdict`).
DISTURBED = 1.25
#: The calibration workloads a case may store (:mod:`bench.sweeps.calibration`): the
#: first one both runs have corrects the timings; every one both have says how disturbed
#: the machine was.
CALIBRATIONS = ("calibration_s", "calibration_compiled_s")


def _machine(case, bsam, csam, n_b, n_c) -> tuple:
    """(the correcting calibration's (baseline, candidate) samples, or None; the machine
    ratio most disturbed among the calibrations both runs have, or None)."""
    correcting, worst = None, None
    for cal in CALIBRATIONS:
        bcal, ccal = bsam.get((case, cal)), csam.get((case, cal))
        if not (bcal and ccal and min(bcal) > 0 and min(ccal) > 0):
            continue
        ratio = statistics.median(ccal) / statistics.median(bcal)
        if worst is None or abs(math.log(ratio)) > abs(math.log(worst)):
            worst = ratio
        if correcting is None and len(bcal) == n_b and len(ccal) == n_c:
            correcting = (bcal, ccal)
    return correcting, worst


def calibrated(case, metric, b, c, bsam, csam):
    """(b, c, baseline samples, candidate samples, note, machine ratio) of a sampled
    timing divided, sample by sample, by the calibration workload timed beside it
    (:data:`CALIBRATIONS`) and scaled back by the baseline's calibration median: a
    machine slower for everything is not a slower method. The machine ratio is the most
    disturbed of the calibrations (:func:`is_disturbed` judges it). Unchanged (note '',
    ratio None) where the runs have no common calibration."""
    bs, cs = bsam.get((case, metric)), csam.get((case, metric))
    if not (bs and cs):
        return b, c, bs, cs, "", None
    correcting, machine = _machine(case, bsam, csam, len(bs), len(cs))
    if correcting is None:
        return b, c, bs, cs, "", machine
    bcal, ccal = correcting
    scale = statistics.median(bcal)
    bn = [v / k * scale for v, k in zip(bs, bcal)]
    cn = [v / k * scale for v, k in zip(cs, ccal)]
    note = (f"timed relative to the calibration workload (the machine ran the calibrations up to "
            f"{machine:.2f}x {'slower' if machine > 1 else 'faster'} than in the baseline)")
    return statistics.median(bn), statistics.median(cn), bn, cn, note, machine


#: The share of a CPU (process over wall time) below which a case's timing samples were
#: taken on a shared core (another process, or the VM's host, had part of it): its timings
#: are then ``disturbed``, not judged (:data:`bench.sweeps.execute.CPU_SHARE`).
SHARE_MIN = 0.85
CPU_SHARE = "timing_cpu_share"


def cpu_share(case, bsam, csam) -> float | None:
    """The lower of the two runs' median CPU shares of ``case``'s timing samples where the
    two differ (a core shared in one run and not, or less, in the other: by more than
    :data:`DISTURBED`); None where they are alike (both runs equally loaded, as when a
    bisect measures two commits side by side) or a run did not record them."""
    shares = [statistics.median(s[(case, CPU_SHARE)]) for s in (bsam, csam) if s.get((case, CPU_SHARE))]
    if len(shares) != 2 or min(shares) <= 0 or max(shares) / min(shares) <= DISTURBED:
        return None
    return min(shares)


def is_disturbed(machine: float | None) -> bool:
    return machine is not None and (machine > DISTURBED or machine < 1 / DISTURBED)


def word_of(ratio: float) -> str:
    return f"{ratio:.2f}x slower" if ratio > 1 else f"{1 / ratio:.2f}x faster"


def _disturbed_verdict(verdict, raw_ratio, machine, threshold):
    """A timing's verdict on a disturbed machine (calibration ratio ``machine``): a
    correction by the calibration cannot be trusted that far (two spinning processes slowed
    compiled step loops 2.5x and an interpreted workload 1.8x), so the timing is
    ``disturbed`` (not judged), unless even its uncorrected change is beyond the threshold
    times the disturbance (a slowdown no load explains)."""
    if verdict == "regression" and raw_ratio > threshold * max(machine, 1.0):
        return verdict
    if verdict == "improved" and raw_ratio < 1.0 / (threshold * max(1.0 / machine, 1.0)):
        return verdict
    return "disturbed"


def _case_rows(case: str, r: _Runs, threshold: float, rtol: float, min_time_s: float, alpha: float) -> list:
    """The comparison rows of one case (see the module docstring for the rules)."""
    (bstat, cstat), (bver, cver), (bwork, cwork) = r.status, r.version, r.worker
    if case not in bstat:
        return [(case, "status", None, None, None, "new", cstat[case], None, None)]
    if case not in cstat:
        return [(case, "status", None, None, None, "missing", bstat[case], None, None)]
    if bver.get(case) != cver.get(case):
        return [(case, "*", None, None, None, "redefined",
                 f"its definition changed (version {bver.get(case)} -> {cver.get(case)}): listed, not judged",
                 None, None)]
    # Timings compare on one machine only; accuracy, statuses and flags on any.
    timed_here = r.same_machine and same_worker(bwork.get(case), cwork.get(case))
    rows = []
    bs, cs = bstat[case], cstat[case]
    if bs == "ok" and cs in BAD_STATUSES:
        rows.append((case, "status", None, None, None, "regression", f"{bs} -> {cs}", None, None))
    elif bs in BAD_STATUSES and cs == "ok":
        rows.append((case, "status", None, None, None, "improved", f"{bs} -> {cs}", None, None))
    (bval, cval), (bsam, csam) = r.values, r.samples
    micro = case in r.micro
    for m in dict.fromkeys([m for (c, m) in cval if c == case] + [m for (c, m) in bval if c == case]):
        b, c = bval.get((case, m)), cval.get((case, m))
        p = floor = None
        if is_timing(m) and b is not None and c is not None and not timed_here:
            verdict, ratio, note = "incomparable", c / b if b else None, (
                f"run on another machine ({bwork.get(case) or '?'} -> {cwork.get(case) or '?'}): "
                f"timings are judged on one machine only")
        elif is_timing(m) and b is not None and c is not None:
            judged_by, need, why = JUDGED_BY.get(m, (None, 0, ""))
            if judged_by and (case, judged_by) in cval and len(csam.get((case, judged_by)) or []) >= need:
                verdict, ratio, note = "info", c / b if b else None, why
            elif case.endswith("/kernels") and (m.startswith("kernel_s_") or m.startswith("linear_solver_")):
                # per-call costs measured once a run, while the other workers compile: the
                # cases' step times, which call these kernels, are judged (unchanged code
                # moved kernel_s_rhs by 1.68x between two quiet runs)
                verdict, ratio, note = "info", c / b if b else None, (
                    "measured once a run while kernels compile; the cases' step times are judged")
            elif m == "cpu_s_per_step" and _timed_too_briefly(case, bval, cval, bsam, csam, min_time_s):
                # a run that stopped early (diverged after a few steps) is timed once, over
                # microseconds: the timer and a cold cache, not the method
                verdict, ratio, note = "same", c / b if b else None, (
                    f"timed once over under {min_time_s:g} s (a run that stopped early): too short to judge")
            else:
                floor = r.floors.get((case, m))
                b_, c_, bs_, cs_, note_cal, machine = calibrated(case, m, b, c, bsam, csam)
                if machine is None and not micro:
                    machine = r.machine_ratio  # an uncalibrated timing: the run's disturbance
                # Micro-benchmarks are per-call medians over many rounds: no floor applies.
                verdict, ratio, note, p = _timing_verdict(
                    m, b_, c_, bs_, cs_, floor, threshold, alpha, 0.0 if micro else min_time_s, micro)
                share = cpu_share(case, bsam, csam)
                if share is None and (case, CPU_SHARE) not in csam and not micro and r.shares_differ:
                    share = min(r.shares)  # a timing without shares of its own: the run's
                if share is not None and share < SHARE_MIN and verdict in ("regression", "improved"):
                    verdict = "disturbed"
                    note = (f"{word_of(ratio)} while the case had {share:.0%} of a CPU in one of the runs "
                            f"(another process shared its core): disturbed, not judged")
                    note_cal = ""
                elif verdict in ("regression", "improved") and is_disturbed(machine) and ratio is not None:
                    # a change the calibration cannot vouch for: withheld (a timing the
                    # calibration explains is the same, and judged so)
                    raw = (b / c if m in TIME_HIGHER_BETTER else c / b) if b > 0 and c > 0 else ratio
                    verdict = _disturbed_verdict(verdict, raw, machine, threshold)
                    if verdict == "disturbed":
                        note = (f"{raw:.2f}x the baseline's time while the machine ran the calibration "
                                f"workload {machine:.2f}x {'slower' if machine > 1 else 'faster'}: disturbed, "
                                f"not judged")
                        note_cal = ""
                if note_cal:
                    note = f"{note}; {note_cal}" if note else note_cal
        elif m in MUST_NOT_MOVE and (bs in BAD_STATUSES or cs in BAD_STATUSES):
            # where a solve that did not converge stopped (an iteration or time limit) is no
            # result; its status is judged above
            verdict, ratio, note = ("same" if b == c else "info"), None, (
                f"the solve did not converge ({bs} -> {cs}): where it stopped is not judged")
        else:
            verdict, ratio, note = _verdict(m, b, c, rtol)
        rows.append((case, m, b, c, ratio, verdict, note, p, floor))
    if any(r[5] in ("regression", "improved", "changed") for r in rows):
        changed = what_changed(case, r)
        if changed:
            rows = [row if row[5] not in ("regression", "improved", "changed") else
                    (*row[:6], f"{row[6]}; {changed}" if row[6] else changed, *row[7:]) for row in rows]
    return rows


def _median_shares(runs: _Runs) -> tuple | None:
    """(baseline, candidate) median over the cases of the share of a CPU their timing
    samples had (None where a run recorded none)."""
    out = []
    for vals in runs.values:
        shares = [v for (case, m), v in vals.items() if m == CPU_SHARE and v is not None]
        if not shares:
            return None
        out.append(statistics.median(shares))
    return tuple(out)


def _machine_ratio(runs: _Runs) -> float | None:
    """Median over the cases of the candidate's calibration median over the baseline's (the
    most disturbed of the calibrations)."""
    (bval, cval) = runs.values
    medians = []
    for cal in CALIBRATIONS:
        ratios = [cval[k] / v for k, v in bval.items() if k[1] == cal and v and cval.get(k)]
        if ratios:
            medians.append(statistics.median(ratios))
    return max(medians, key=lambda r: abs(math.log(r))) if medians else None


def compare_runs(store, baseline: str | None = None, candidate: str | None = None,
                 threshold: float = 1.5, rtol: float = 1e-3, min_time_s: float = 0.05,
                 alpha: float = 0.05, history: bool = True) -> Comparison:
    """Compare ``candidate`` (default: the latest run) with ``baseline`` (default: the
    previous run of the same suite on the same machine); ``history``: learn each timing's
    noise floor from the earlier runs (see the module docstring)."""
    if not (isinstance(threshold, (int, float)) and threshold > 1.0):
        raise ValueError(f"threshold must be a ratio > 1 (e.g. 1.5), got {threshold!r}")
    if not (isinstance(alpha, (int, float)) and 0.0 < alpha < 1.0):
        raise ValueError(f"alpha must be a probability in (0, 1) (e.g. 0.05), got {alpha!r}")
    baseline, candidate = _pair(store, baseline, candidate)
    B, C = store.results(baseline), store.results(candidate)
    cver = C.groupby("case_id")["version"].first().to_dict() if "version" in C else {}
    earlier = [r for r in _earlier_runs(store, candidate) if r != baseline] + [baseline] if history else []
    same = same_machine(store.run_info(baseline)["machine"], store.run_info(candidate)["machine"])
    floors = noise_floors(store, earlier, cver, threshold) if earlier and same else {}
    runs = _Runs.read(B, C, floors, (store.run_info(baseline), store.run_info(candidate)))
    cases = list(dict.fromkeys(list(runs.status[1]) + list(runs.status[0])))
    rows = [row for case in cases for row in _case_rows(case, runs, threshold, rtol, min_time_s, alpha)]
    table = pd.DataFrame(rows, columns=["case_id", "metric", "baseline", "candidate", "ratio", "verdict", "note",
                                        "p_value", "floor"])
    judged = set(table.loc[~table["verdict"].isin(UNJUDGED), "case_id"])
    return Comparison(baseline, candidate, table,
                      {"threshold": threshold, "alpha": alpha, "rtol": rtol,
                       "history_runs": len(earlier[-HISTORY_RUNS:]), "noise_floors": len(floors),
                       "cases": len(cases), "judged": len(judged),
                       "machine_ratio": runs.machine_ratio, "same_machine": runs.same_machine,
                       "disturbed": int((table["verdict"] == "disturbed").sum()),
                       "cpu_shares": runs.shares})


def format_comparison(cmp: Comparison, show=("regression", "changed"), limit: int = 30) -> str:
    """A plain-text summary of the comparison: counts, the rules' settings and (up to
    ``limit``) the rows whose verdict is in ``show``; the report lists every row."""
    t = cmp.table[cmp.table["verdict"].isin(show)]
    st = cmp.settings
    lines = [f"baseline {cmp.baseline}  candidate {cmp.candidate}",
             "counts: " + ", ".join(f"{k} {v}" for k, v in cmp.counts().items())]
    if st:
        lines.append(f"timings: factor {st['threshold']:g} and rank test p <= {st['alpha']:g}; noise floors of "
                     f"{st['noise_floors']} timings from {st['history_runs']} earlier run(s)")
    if len(t):
        w = max(10, min(70, int(t["case_id"].str.len().max())))
        lines.append(f"{'verdict':12s} {'case':{w}s} {'metric':24s} {'baseline':>12s} {'candidate':>12s}  note")
        for r in list(t.itertuples())[:limit]:
            fb = "" if r.baseline is None or (isinstance(r.baseline, float) and math.isnan(r.baseline)) else f"{r.baseline:.4g}"
            fc = "" if r.candidate is None or (isinstance(r.candidate, float) and math.isnan(r.candidate)) else f"{r.candidate:.4g}"
            lines.append(f"{r.verdict:12s} {r.case_id[:w]:{w}s} {r.metric:24s} {fb:>12s} {fc:>12s}  {r.note}")
        if len(t) > limit:
            lines.append(f"... and {len(t) - limit} more (the report lists them all)")
    if "judged" in st:
        lines.insert(2, f"judged {st['judged']} of {st['cases']} cases"
                        + (f" ({st['cases'] - st['judged']} redefined, incomparable, new or missing: listed, "
                           f"not judged)" if st['judged'] < st['cases'] else ""))
    at = 3
    if st.get("same_machine") is False:
        lines.insert(at, "machine: the baseline ran on another machine: accuracy, statuses and flags are judged, "
                         "timings are not (name a machine with --machine NAME or MSKBENCH_MACHINE)")
        at += 1
    machine = st.get("machine_ratio")
    if machine and is_disturbed(machine):
        lines.insert(at, f"machine: the calibration workload ran {machine:.2f}x "
                         f"{'slower' if machine > 1 else 'faster'} than in the baseline (median over the cases): "
                         f"the machine was disturbed")
    shares = st.get("cpu_shares")
    if shares and min(shares) < SHARE_MIN:
        lines.insert(at, f"machine: the timed cases had {shares[1]:.0%} of a CPU (median; {shares[0]:.0%} in the "
                         f"baseline): another process shared the cores, the machine was disturbed; timings that "
                         f"moved beyond what that explains are not judged")
    if st.get("disturbed"):
        lines.append(f"disturbed: {st['disturbed']} timing(s) moved while the machine was disturbed and are not "
                     f"judged; measure again on a quiet machine")
    redefined = cmp.table.loc[cmp.table["verdict"] == "redefined", "case_id"].tolist()
    if redefined:
        lines.append(f"redefined (listed, not judged): {', '.join(redefined[:8])}"
                     + (f" and {len(redefined) - 8} more" if len(redefined) > 8 else ""))
    if cmp.has_regression:
        lines.append("REGRESSION")
    elif st.get("judged") == 0:
        lines.append("nothing judged: no case of the candidate has the same definition as in the baseline "
                     "(exit 3)")
    elif st.get("disturbed"):
        lines.append("no regression among the timings judged; disturbed timings not judged (exit 3)")
    else:
        lines.append("no regression")
    return "\n".join(lines)
