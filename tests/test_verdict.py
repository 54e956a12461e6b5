"""One verdict: ``mskbench run``'s exit code and the report's headline apply the same rule
(:mod:`bench.results.verdict`), over every status a case can have, references certified or
not, and with or without a regression against a baseline."""

from __future__ import annotations

import itertools
import re
from argparse import Namespace

import pytest

from mskbench.bench.commands.run import _verdict as run_exit_code
from mskbench.bench.harness.report import write_run_report
from mskbench.bench.results.compare import compare_runs
from mskbench.bench.results.store import STATUSES, ResultRow, ResultsStore
from mskbench.bench.results.verdict import Outcome, run_verdict

CASE = ("kick/kick_ramp/explicit/rk4/h=0.001", "kick", "explicit", "rk4")
REFERENCE = ("kick/kick_ramp/reference", "kick", "reference", "radau+cvodes")


def _run(store, status: str, reference: str, stable: float = 1.0) -> str:
    """A run of one fixed-step case with ``status`` and one reference (``certified``, ``not``
    certified, or ``failed`` to solve)."""
    run = store.begin_run("quick", git_commit=None, machine={}, versions={})
    params = {"step_s": 1e-3, "scenario": "kick_ramp"}
    message = "" if status == "ok" else f"{status}: what happened"
    store.add_case(run, [ResultRow(*CASE, params, "stable", stable, "1", status, message, version="v1",
                                   kind="case"),
                         ResultRow(*CASE, params, "rms_error_deg", 0.01, "deg", status, message, version="v1",
                                   kind="case")])
    ref_status = "failed" if reference == "failed" else "ok"
    rows = [ResultRow(*REFERENCE, {"scenario": "kick_ramp"}, "ref_agreement_deg", 1e-9 if reference == "certified"
                      else 0.3, "deg", ref_status, "" if reference == "certified" else "the solvers disagree",
                      version="v1", kind="reference")]
    if reference != "failed":
        rows.append(ResultRow(*REFERENCE, {"scenario": "kick_ramp"}, "certified", float(reference == "certified"),
                              "1", "ok", version="v1", kind="reference"))
    store.add_case(run, rows)
    store.finish_run(run)
    return run


@pytest.fixture(autouse=True)
def figures_not_drawn(monkeypatch):
    """The reports' figures are made but not drawn: the verdict is text, and drawing them is
    what a report's time goes to."""
    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: None)


def _headline(path) -> str:
    html = open(path, encoding="utf-8").read()
    return re.search(r"Verdict: <strong class='\w+'>(\w+)</strong>", html).group(1)


@pytest.mark.parametrize("status, reference, compared", list(itertools.product(
    STATUSES, ("certified", "not", "failed"), (None, "same", "regressed"))))
def test_the_exit_code_and_the_headline_are_one_verdict(tmp_path, status, reference, compared):
    out = tmp_path / "out"
    out.mkdir()
    with ResultsStore(out / "results.sqlite") as store:
        baseline = _run(store, "ok", "certified") if compared else None
        run = _run(store, status, reference, stable=0.0 if compared == "regressed" else 1.0)
    args = Namespace(compare_to=baseline)
    code = run_exit_code(args, str(out), run, baseline)
    if not compared:  # the engine writes the run's report when the run ends
        with ResultsStore(out / "results.sqlite", readonly=True) as store:
            write_run_report(store, run, out / "report.html")
    headline = _headline(out / "report.html")
    assert {0: "PASS", 1: "FAIL", 3: "INCONCLUSIVE"}[code] == headline
    regressed = False
    if compared:  # the comparison's own rules: a status turning bad, a flag falling, ...
        with ResultsStore(out / "results.sqlite", readonly=True) as store:
            regressed = compare_runs(store, baseline, run).has_regression
        assert regressed or compared == "same"
    failed = status == "failed" or regressed
    expected = "FAIL" if failed else "INCONCLUSIVE" if reference != "certified" else "PASS"
    assert headline == expected, (status, reference, compared)


def test_expected_results_of_the_sweeps_are_counted_not_failed(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run = _run(store, "unstable", "certified", stable=0.0)
        verdict = run_verdict(store.results(run))
    assert verdict.outcome is Outcome.PASS and verdict.exit_code == 0
    assert verdict.finding("expected").detail == "1 unstable"
    assert verdict.lines() == ["verdict: PASS"]
