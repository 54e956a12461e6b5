"""The HTML report: escapes what comes from users, shows failures, renders without data."""

from bench.store import ResultRow, ResultsStore
from reports import render_report


def test_user_strings_are_escaped_and_failures_listed(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("<b>suite</b>", git_commit="<i>", machine={"cpu": "<script>x</script>"},
                          versions={})
        s.add_case(run, [ResultRow("kick/<script>alert(1)</script>", "kick", "explicit", "rk4",
                                   {"step_s": 0.01}, "stable", 0.0, "1", "unstable",
                                   "diverged & <gone>")])
        s.add_case(run, [ResultRow("ok-case", "kick", "explicit", "rk4", {"step_s": 0.001},
                                   "rms_error_deg", 0.01, "deg", "ok")])
        html = render_report(s, run)
    assert "<script>" not in html and "&lt;script&gt;" in html
    assert "diverged &amp; &lt;gone&gt;" in html
    assert "Cases not ok" in html and "unstable" in html


def test_interrupted_run_is_labelled(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("quick", git_commit=None, machine={}, versions={})
        html = render_report(s, run)
    assert "interrupted run" in html and "No results recorded" in html
