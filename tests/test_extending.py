"""The README's "Adding a problem / a method / a study / a command" holds: each is one
module (written here into a temporary directory, as a user would write it) plus at most
one registry line, and it then runs everywhere the built-in ones do."""

from __future__ import annotations

import importlib
import sqlite3
import sys
import textwrap
from dataclasses import replace

import numpy as np
import pytest

from mskbench.bench.cli import main
from mskbench.formulations.model.scenario import ExcitationSchedule


def _module(tmp_path, monkeypatch, name: str, source: str):
    """Write ``source`` as module ``name`` in a temporary directory and import it."""
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop(name, None)
    return importlib.import_module(name)


PROBLEM = '''
    """A user's problem: one De Groote muscle-tendon unit on a hinge, as its own module."""
    from dataclasses import replace

    from mskbench.formulations.problems import single_mtu


    def build():
        return replace(single_mtu.build(), name="tmp_mtu", description="a user's muscle on a hinge")
'''


def test_a_problem_in_its_module_and_one_registry_line_runs_in_the_quick_suite(tmp_path, monkeypatch, capsys):
    from mskbench.bench.harness.suites import quick
    from mskbench.bench.methods import METHODS
    from mskbench.formulations import catalog

    mod = _module(tmp_path, monkeypatch, "tmp_user_problem", PROBLEM)
    monkeypatch.setitem(catalog.PROBLEMS, "tmp_mtu", mod.build)  # the one registry line
    mine = [s for s in quick() if getattr(s, "problem", None) == "tmp_mtu"]
    assert {s.method for s in mine} == set(METHODS)
    assert {(s.form, s.variant) for s in mine} >= {("explicit", None), ("implicit", None), ("mujoco", "matched"),
                                                   ("mujoco", "native")}
    out = tmp_path / "out"
    code = main(["run", "--suite", "quick", "--problem", "tmp_mtu", "--method", "rk4", "--method", "rosenbrock1",
                 "--workers", "0", "--backend", "vm", "--quiet", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    con = sqlite3.connect(out / "results.sqlite")
    rows = con.execute("SELECT method, status FROM results WHERE problem='tmp_mtu' AND kind='case' "
                       "AND metric='stable'").fetchall()
    con.close()
    assert {m for m, _ in rows} == {"rk4", "rosenbrock1"} and len(rows) == 6
    assert {st for _, st in rows} <= {"ok", "unstable"} and ("rosenbrock1", "ok") in rows


TABLEAU = '''
    """A user's method: Heun's method, its tableau as class data, nothing else."""
    from mskbench.bench.methods.explicit import ExplicitRungeKutta


    class Heun(ExplicitRungeKutta):
        name, order = "heun_tmp", 2
        description = "Heun's method (explicit trapezoidal rule)"
        A = ((0.0, 0.0), (1.0, 0.0))
        B = (0.5, 0.5)
        C = (0.0, 1.0)
'''

NEW_FAMILY = '''
    """A family without a C step loop: the explicit midpoint rule written as its own step."""
    from mskbench.bench.methods.base import FixedStepMethod


    class ExplicitMidpoint(FixedStepMethod):
        name, order, form_kind, family = "midpoint_tmp", 2, "explicit", "midpoint_tmp"
        description = "x+ = x + h F(x + h/2 F(x, u), u(t + h/2))"

        def _step_impl(self, t, x, h, excitation, state, counters):
            k1 = self.form.state_derivative(x, excitation(t))
            k2 = self.form.state_derivative(x + 0.5 * h * k1, excitation(t + 0.5 * h))
            counters.rhs += 2
            return x + h * k2, state, "ok"
'''


def _short_kick():
    from mskbench.formulations import cached_form, get_problem

    p = get_problem("kick_compliant")
    sc = replace(p.scenario(), duration=0.1, excitation=ExcitationSchedule((0.0,), ((0.3,) * p.n_muscles,)))
    return cached_form("kick_compliant", "explicit"), sc


def test_a_tableau_in_one_file_runs_on_both_backends(tmp_path, monkeypatch):
    from mskbench.bench.methods import METHODS, registry, simulate

    mod = _module(tmp_path, monkeypatch, "tmp_user_tableau", TABLEAU)
    found = registry.collect([mod])  # what the registry does with every family module
    assert list(found) == ["heun_tmp"]
    monkeypatch.setitem(METHODS, "heun_tmp", found["heun_tmp"])
    form, sc = _short_kick()
    vm, compiled = (simulate(form, "heun_tmp", sc, 1e-4, backend=b) for b in ("vm", "compiled"))
    assert vm.status == compiled.status == "ok" and compiled.backend == "compiled"
    assert np.max(np.abs(vm.x - compiled.x)) <= 1e-10 * max(1.0, np.max(np.abs(vm.x)))


def test_a_family_without_a_c_loop_runs_on_the_vm_saying_so(tmp_path, monkeypatch):
    from mskbench.bench.methods import METHODS, registry, simulate

    mod = _module(tmp_path, monkeypatch, "tmp_user_family", NEW_FAMILY)
    monkeypatch.setitem(METHODS, "midpoint_tmp", registry.collect([mod])["midpoint_tmp"])
    form, sc = _short_kick()
    res = simulate(form, "midpoint_tmp", sc, 1e-4, backend="compiled")
    assert res.status == "ok" and res.backend == "vm"
    assert "'midpoint_tmp' family has no C step loop" in res.extra["backend_note"]
    rk4 = simulate(form, "rk4", sc, 1e-4, backend="vm")
    assert np.max(np.abs(res.x[:, :2] - rk4.x[:, :2])) < 1e-6  # second order at 0.1 ms: close to RK4


STUDY = '''
    """A user's study and its report section, in one module."""
    from dataclasses import dataclass

    from mskbench.bench.studies.base import Study, row
    from mskbench.reports.format import table, text, value
    from mskbench.reports.sections import Section


    @dataclass(frozen=True)
    class ToyStudy(Study):
        kind = "toy"
        problem: str = "kick"
        n: int = 3

        @property
        def n_cases(self):
            return self.n

        @property
        def title(self):
            return f"toy study of {self.problem}"

        def run(self, data_dir=None, cache_dir=None, log=print):
            for k in range(self.n):
                yield [row(f"{self.problem}/toy/{k}", self.problem, "toy", "count", {"k": k}, "square", k * k)], {}


    def toy_section(ctx):
        rows = ctx.of_kind("study:toy")
        if rows.empty:
            return ""
        return table(["case", "square"], [[text(r.case_id), value(r.square)] for r in rows.itertuples()], left=1)


    SECTION = Section("toy", "Toy study", toy_section)
'''


def test_a_study_with_a_section_appears_in_the_report_and_its_navigation(tmp_path, monkeypatch):
    from mskbench.bench.harness.engine import run
    from mskbench.bench.harness.options import RunOptions
    from mskbench.reports import sections

    mod = _module(tmp_path, monkeypatch, "tmp_user_study", STUDY)
    monkeypatch.setattr(sections, "SECTIONS", sections.SECTIONS + (mod.SECTION,))  # the one registry line
    out = tmp_path / "out"
    out.mkdir()
    run([mod.ToyStudy()], str(out), RunOptions(suite="toy", workers=0, console="quiet"))
    html = (out / "report.html").read_text()
    assert "<a href='#toy'>Toy study</a>" in html and "<h2 id='toy'>Toy study</h2>" in html
    section = html[html.index("<h2 id='toy'>"):]
    assert all(f"kick/toy/{k}" in section for k in range(3)) and "<td>4</td>" in section
    con = sqlite3.connect(out / "results.sqlite")
    kinds = {k for (k,) in con.execute("SELECT DISTINCT kind FROM results")}
    con.close()
    assert kinds == {"study:toy"}


COMMAND = '''
    """A user's command: ``mskbench hello``."""


    def add_arguments(parser):
        parser.add_argument("--to", default="kick")


    def run(args):
        print(f"hello, {args.to}")
        return 0
'''


def test_a_command_in_its_module_appears_in_help_and_runs(tmp_path, monkeypatch, capsys):
    from mskbench.bench import commands

    mod = _module(tmp_path, monkeypatch, "tmp_user_command", COMMAND)
    line = commands.Command("hello", mod.__name__, "say hello to the named problem")
    monkeypatch.setattr(commands, "COMMANDS", commands.COMMANDS + (line,))  # the one registry line
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "say hello to the named problem" in capsys.readouterr().out
    assert main(["hello", "--to", "stiff_arm"]) == 0
    assert "hello, stiff_arm" in capsys.readouterr().out


def test_help_imports_no_command():
    """``mskbench --help`` loads no command module (and so none of the catalog, casadi or
    pandas): the parser of a command is built only for the command given."""
    import subprocess
    import sys

    code = ("import sys\nfrom mskbench.bench.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n"
            "    pass\nheavy = sorted(m for m in sys.modules if m.split('.')[0] in ('casadi', 'pandas', 'mujoco', "
            "'matplotlib', 'scipy') or m.startswith('mskbench.bench.commands.'))\nprint('loaded:', heavy)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "loaded: []" in proc.stdout, proc.stdout[-2000:]
