"""The HTML report: escapes what comes from users, shows failures, renders without data."""

from mskbench.bench.results.store import ResultRow, ResultsStore
from mskbench.bench.results.verdict import run_verdict
from mskbench.reports import render_report


def test_user_strings_are_escaped_and_failures_listed(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("<b>suite</b>", git_commit="<i>", machine={"cpu": "<script>x</script>"},
                          versions={})
        s.add_case(run, [ResultRow("kick/<script>alert(1)</script>", "kick", "explicit", "rk4",
                                   {"step_s": 0.01}, "stable", 0.0, "1", "unstable",
                                   "diverged & <gone>")])
        s.add_case(run, [ResultRow("ok-case", "kick", "explicit", "rk4", {"step_s": 0.001},
                                   "rms_error_deg", 0.01, "deg", "ok")])
        s.add_case(run, [ResultRow("bug-case", "kick", "explicit", "rk4", {"step_s": 0.002},
                                   "cpu_s", 0.0, "s", "failed", "RuntimeError: <broken>")])
        html = render_report(s, run, verdict=run_verdict(s.results(run)))
    assert "<script>" not in html and "&lt;script&gt;" in html
    assert "diverged &amp; &lt;gone&gt;" in html
    verdict = html[html.index("id='verdict'"):html.index("</ul>", html.index("id='verdict'"))]
    # the error is the verdict's; the unstable step is an expected result, counted, not listed
    assert "FAIL" in verdict and "1 case(s) failed by an error" in verdict and "bug-case" in verdict
    assert "RuntimeError: &lt;broken&gt;" in verdict and "1 unstable" in verdict and "alert" not in verdict


def test_interrupted_run_is_labelled(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("quick", git_commit=None, machine={}, versions={})
        html = render_report(s, run)
    assert "interrupted run" in html and "No fixed-step results recorded" in html


def test_backend_and_harness_overhead_are_shown_and_a_mixed_run_says_so(tmp_path):
    def case(run, s, h, backend, note=None):
        params = {"step_s": h, "backend": backend, **({"backend_note": note} if note else {})}
        base = (f"kick/kick_ramp/implicit/rosenbrock1/h={h:g}", "kick", "implicit", "rosenbrock1", params)
        s.add_case(run, [ResultRow(*base, metric, value, "1", "ok")
                         for metric, value in (("stable", 1.0), ("cpu_s_per_step", 2e-6),
                                               ("kernel_s_per_step", 1.6e-6), ("harness_overhead", 0.25))])

    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("quick", git_commit=None, machine={}, versions={})
        case(run, s, 1e-3, "compiled")
        case(run, s, 1e-2, "compiled")
        one = render_report(s, run)
        case(run, s, 2e-2, "vm", note="compiled backend unavailable, ran on the VM: no C compiler")
        mixed = render_report(s, run)
    assert "compiled 2" in one and "mixes backends" not in one
    assert "id='cost'" in one and "harness overhead" in one and ">0.25<" in one
    assert "mixes backends" in mixed and "no C compiler" in mixed


def test_paper000_section_reads_its_own_scenario_by_row_kind():
    """The paper 000 rows come from the sweep summary and cases of its 4 s scenario, found by
    row kind and scenario, not by case-id suffixes; the quick suite's short scenario is not it."""
    import pandas as pd

    from mskbench.reports.paper000 import paper000_rows

    def rec(kind, scenario, step=None, **metrics):
        params = {"scenario": scenario, **({"step_s": step} if step else {})}
        return dict(case_id=f"stiff_arm/{scenario}/implicit/rosenbrock1/{'summary' if step is None else step}",
                    problem="stiff_arm", form="implicit", method="rosenbrock1", kind=kind, params=params,
                    step_s=step, status="ok", **metrics)

    table = pd.DataFrame([rec("summary", "ramp_short", max_stable_step_s=0.01),
                          rec("summary", "ramp", max_stable_step_s=0.02),
                          rec("case", "ramp_short", 0.003, rms_error_deg=9.0, stable=1.0),
                          rec("case", "ramp", 0.003, rms_error_deg=0.5, stable=1.0)])
    rows = paper000_rows(table, "stiff_arm")
    assert rows["max_stable"] == 0.02 and rows["rms_3ms"] == 0.5
    assert paper000_rows(table[table["params"].map(lambda p: p["scenario"] == "ramp_short")], "stiff_arm") is None


def test_paper000_section_keeps_each_das3_path_set_apart():
    """Rows of two das3 path sets in one run (Rosenbrock-1 at 3 ms and the DAS3 study's path
    checks): each problem's column reads its own rows only, and the reasons name its path set
    and its own path error."""
    import pandas as pd

    from mskbench.reports.paper000 import das3_why, paper000_rows

    def ros(problem, step, rms):
        return dict(case_id=f"{problem}/paper000/implicit/rosenbrock1/{step or 'summary'}", problem=problem,
                    form="implicit", method="rosenbrock1", kind="summary" if step is None else "case",
                    params={"scenario": "paper000", **({"step_s": step} if step else {})}, step_s=step, status="ok",
                    rms_error_deg=rms, stable=1.0, max_stable_step_s=0.005)

    def path(problem, element, mm):
        return dict(case_id=f"{problem}/checks/paths/{element}", problem=problem, form="path", method="musclepoly",
                    kind="study:das3", params={}, step_s=None, status="ok", path_rms_mm=mm)

    table = pd.DataFrame([ros("das3", None, None), ros("das3", 0.003, 0.124), path("das3", "a", 10.0),
                          path("das3", "b", 12.0), ros("das3_2019", None, None), ros("das3_2019", 0.003, 0.083),
                          path("das3_2019", "a", 5.0), path("das3_2019", "b", 7.0)])
    d22, d19 = paper000_rows(table, "das3"), paper000_rows(table, "das3_2019")
    assert (d22["rms_3ms"], d19["rms_3ms"]) == (0.124, 0.083)
    assert (d22["paths"]["median_mm"], d19["paths"]["median_mm"]) == (11.0, 6.0)
    why = das3_why(d19, "das3_2019")
    assert "musclepoly_2019.txt" in why and "median RMS difference 6 mm" in why and "not a fit" not in why
    assert "not a fit of das3.osim's own paths" in das3_why(d22, "das3")


def test_solver_section_sets_the_solvers_side_by_side(tmp_path):
    """Real rows of a small SolverStudy: one table per NLP, each solver and mode a row, the
    fastest converged one in bold; the time-optimal kick's own table does not take them."""
    from mskbench.bench.harness.executor import study_kind
    from mskbench.bench.studies.solvers import SolverStudy

    study = SolverStudy(forms=("explicit",), sizes=(10,), solvers=("ipopt", "fatrop"), compiles=("expand",),
                        repeats=1)
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("quick", git_commit=None, machine={}, versions={})
        for rows, _ in study.run(log=lambda *a: None):
            for r in rows:
                r.kind = study_kind(study)
            s.add_case(run, rows)
        html = render_report(s, run)
    sec = html[html.index("id='solvers'"):]
    assert "kick_time_optimal/explicit/trapezoidal/G=10" in sec
    assert sec.count("<tr style='font-weight:bold'>") == 1
    assert "<td class='l'>ipopt</td>" in sec and "<td class='l'>fatrop</td>" in sec
    assert "id='kick'" not in html  # no KickStudy rows: no time-optimal kick section


def test_moco_table_gives_a_speed_ratio_only_where_both_sides_converged(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("nightly", git_commit=None, machine={}, versions={})
        for tol, moco_ok in ((1e-3, True), (1e-4, False)):
            cid = f"g/moco/tol={tol:g}/MocoInverse"
            st = "ok" if moco_ok else "not_converged"
            rows = [ResultRow(cid, "g", "moco", "MocoInverse", {"tolerance": tol}, m, v, "1", st, "x",
                              kind="study:moco")
                    for m, v in (("converged", float(moco_ok)), ("runs_converged", 3.0 if moco_ok else 1.0),
                                 ("objective", 0.062), ("wall_s", 60.0))]
            rows.append(ResultRow(cid, "g", "moco", "MocoInverse", {"tolerance": tol}, "speedup_ours_vs_moco",
                                  600.0 if moco_ok else None, "1", st, "", kind="study:moco"))
            s.add_case(run, rows)
        html = render_report(s, run)
    sec = html[html.index("id='moco'"):]
    assert "600.0x" in sec and sec.count("no ratio: a side did not converge") == 1


def test_every_method_and_transcription_has_its_own_colour():
    """The legend mskbench writes every report with gives each method, transcription and
    adaptive solver its own colour, however many there are (the palette is generated)."""
    from mskbench.bench.harness.report import legend
    from mskbench.reports.style import Legend, palette

    names = legend()
    assert len({Legend(names).colour(n) for n in names}) == len(names)
    assert len(set(palette(200))) == 200
