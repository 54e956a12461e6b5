"""The verdict of a run: the one rule that both ``mskbench run``'s exit code and the report's
headline apply.

A run is judged from its stored rows and, when it was compared with a baseline, the
comparison (:func:`run_verdict`):

1. **FAIL** (exit 1) — a regression against the baseline, or a case that failed by an
   error (an exception, a crashed worker, a model that could not be imported:
   :func:`failed_by_error`).
2. **INCONCLUSIVE** (exit 3) — nothing failed, but a reference is not certified (its two
   solvers did not agree, or one did not solve): the errors measured against it are not
   certified, so the run says nothing sure about accuracy there; or the comparison with
   the baseline judged nothing (every case redefined, new or missing), or left timings
   that moved unjudged because the machine was disturbed while they were measured
   (:func:`comparison_findings`).
3. **PASS** (exit 0) — otherwise.

Unstable and non-converged fixed-step cases are the expected results of the stability
sweeps, and a timed-out case is a result with its status: they are counted in the verdict's
findings and never make a run fail.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import pandas as pd

#: Reference rows: a reference that did not solve is uncertified, not an error.
REFERENCE_KINDS = ("reference", "native_reference")


class Outcome(StrEnum):
    """What a run's verdict is, and the exit code ``mskbench run`` gives it."""

    PASS = "PASS"
    FAIL = "FAIL"
    INCONCLUSIVE = "INCONCLUSIVE"

    @property
    def exit_code(self) -> int:
        return {"PASS": 0, "FAIL": 1, "INCONCLUSIVE": 3}[self.value]


@dataclass(frozen=True)
class Finding:
    """One thing the verdict found.

    Attributes
    ----------
    kind : str
        ``regressions``, ``no_regression``, ``nothing_judged``, ``disturbed``,
        ``not_compared``, ``failed``, ``no_failure``, ``uncertified``, ``certified``,
        ``expected`` or ``timeouts``.
    outcome : Outcome
        What it makes the run: FAIL, INCONCLUSIVE, or PASS (it fails nothing).
    count : int
    cases : tuple of (str, str)
        (case id, its one-line message or note) of what it counts, in run order.
    detail : str
        Plain-text context: the baseline run, the counts per status.
    """

    kind: str
    outcome: Outcome
    count: int = 0
    cases: tuple = ()
    detail: str = ""


@dataclass(frozen=True)
class Verdict:
    """A run's verdict (:func:`run_verdict`): its outcome and what it found."""

    outcome: Outcome
    findings: tuple

    @property
    def exit_code(self) -> int:
        return self.outcome.exit_code

    def finding(self, kind: str) -> Finding | None:
        return next((f for f in self.findings if f.kind == kind), None)

    def lines(self) -> list[str]:
        """The verdict in plain text, one line per finding that is not a pass."""
        out = [f"verdict: {self.outcome.value}"]
        for f in self.findings:
            if f.outcome is not Outcome.PASS:
                head = {"regressions": f"{f.count} regression(s) against run {f.detail}",
                        "failed": f"{f.count} case(s) failed by an error",
                        "uncertified": f"{f.count} reference(s) not certified: the errors measured against "
                                       f"them are not certified",
                        "nothing_judged": f"nothing judged against run {f.detail}: none of the {f.count} "
                                          f"case(s) has the same definition in both runs",
                        "disturbed": f"{f.count} timing(s) not judged against run {f.detail}: the machine "
                                     f"was disturbed while they were measured; measure again on a quiet "
                                     f"machine"}[f.kind]
                out.append(f"  {head}:")
                out += [f"    {case}: {message}" for case, message in f.cases[:5]]
                if f.count > 5:
                    out.append(f"    ... and {f.count - 5} more (see the report)")
        return out


def _first_line(message) -> str:
    return str(message).splitlines()[0] if isinstance(message, str) and message else ""


def _kinds(results: pd.DataFrame) -> pd.Series:
    return results["kind"] if "kind" in results else pd.Series("", index=results.index)


def failed_by_error(results: pd.DataFrame) -> pd.DataFrame:
    """One row per case of a run that failed by an error (an exception, a crashed worker,
    a model that could not be imported), not by a numerical outcome: unstable, not
    converged and timed-out cases are results, and so is a reference that did not solve
    (it is reported as uncertified). ``results``: the store's rows of one run."""
    if not len(results):
        return results
    bad = results[(results["status"] == "failed") & ~_kinds(results).isin(REFERENCE_KINDS)]
    return bad.groupby("case_id", sort=False).first().reset_index()


def uncertified_references(results: pd.DataFrame) -> pd.DataFrame:
    """One row per reference of the run that is not certified (``certified`` not 1, or
    missing because it did not solve), with its message."""
    refs = results[_kinds(results).isin(REFERENCE_KINDS)] if len(results) else results
    if not len(refs):
        return refs
    rows = []
    for case_id, g in refs.groupby("case_id", sort=False):
        cert = g.loc[g["metric"] == "certified", "value"]
        value = float(cert.iloc[0]) if len(cert) and cert.iloc[0] is not None else np.nan
        if value != 1:
            rows.append({"case_id": case_id, "message": next((m for m in g["message"] if m), "")})
    return pd.DataFrame(rows, columns=["case_id", "message"])


def comparison_findings(comparison) -> list:
    """What a comparison with a baseline adds to a verdict: its regressions (FAIL);
    nothing judged, or timings left unjudged on a disturbed machine (INCONCLUSIVE: say so,
    measure again); else no regression. ``mskbench compare``'s exit code is the outcome of
    these alone (:func:`comparison_verdict`)."""
    reg = comparison.regressions
    st = comparison.settings or {}
    out = []
    if len(reg):
        out.append(Finding("regressions", Outcome.FAIL, len(reg), tuple(
            (str(r.case_id), f"{r.metric} ({r.note})") for r in reg.itertuples()), str(comparison.baseline)))
    if st.get("cases") and st.get("judged") == 0:
        out.append(Finding("nothing_judged", Outcome.INCONCLUSIVE, int(st["cases"]),
                           detail=str(comparison.baseline)))
    disturbed = comparison.table[comparison.table["verdict"] == "disturbed"]
    if len(disturbed):
        out.append(Finding("disturbed", Outcome.INCONCLUSIVE, len(disturbed), tuple(
            (str(r.case_id), f"{r.metric} ({r.note})") for r in disturbed.itertuples()), str(comparison.baseline)))
    if not out:
        out.append(Finding("no_regression", Outcome.PASS, detail=str(comparison.baseline)))
    return out


def _outcome(findings) -> Outcome:
    outcomes = {f.outcome for f in findings}
    return (Outcome.FAIL if Outcome.FAIL in outcomes else
            Outcome.INCONCLUSIVE if Outcome.INCONCLUSIVE in outcomes else Outcome.PASS)


def comparison_verdict(comparison) -> Verdict:
    """The verdict of a comparison alone (``mskbench compare``'s exit code: 0 no
    regression, 1 a regression, 3 nothing judged or timings disturbed)."""
    findings = tuple(comparison_findings(comparison))
    return Verdict(_outcome(findings), findings)


def run_verdict(results: pd.DataFrame, comparison=None) -> Verdict:
    """The verdict of one run (module docstring). ``results``: the store's rows of the run
    (:meth:`~bench.results.store.ResultsStore.results`); ``comparison``: its
    :class:`~bench.results.compare.Comparison` with a baseline, if it was compared."""
    findings = []
    if comparison is not None:
        findings += comparison_findings(comparison)
    else:
        findings.append(Finding("not_compared", Outcome.PASS))
    failed = failed_by_error(results)
    findings.append(Finding("failed", Outcome.FAIL, len(failed), tuple(
        (str(r.case_id), _first_line(r.message)) for r in failed.itertuples())) if len(failed)
        else Finding("no_failure", Outcome.PASS))
    unc = uncertified_references(results)
    n_refs = int(results[_kinds(results).isin(REFERENCE_KINDS)]["case_id"].nunique()) if len(results) else 0
    if len(unc):
        findings.append(Finding("uncertified", Outcome.INCONCLUSIVE, len(unc), tuple(
            (str(r.case_id), _first_line(r.message)) for r in unc.itertuples())))
    elif n_refs:
        findings.append(Finding("certified", Outcome.PASS, n_refs))
    sims = results[_kinds(results) == "case"] if len(results) else results
    if len(sims):
        status = sims.groupby("case_id", sort=False)["status"].first().value_counts()
        expected = {k: int(status[k]) for k in ("unstable", "not_converged") if k in status}
        if expected:
            findings.append(Finding("expected", Outcome.PASS, sum(expected.values()),
                                    detail=", ".join(f"{v} {k}" for k, v in expected.items())))
        if "timeout" in status:
            findings.append(Finding("timeouts", Outcome.PASS, int(status["timeout"])))
    return Verdict(_outcome(findings), tuple(findings))
