"""Per-case versions: a sweep's is its definition alone (code changes are judged, not
redefinitions), a study's its parameters and own code (an explicit ``version`` overrides
the source); the components name the code a sweep ran."""

import importlib
import sys
import textwrap

from mskbench.bench.results.versioning import code_hash, study_version, sweep_components, sweep_version

STUDIES = '''
from dataclasses import dataclass


def helper(x):
    return x + 1


@dataclass(frozen=True)
class StudyA:
    n: int = 3

    def run(self):
        return helper(self.n)
'''


def _load(tmp_path, monkeypatch, source, name="mskbench_tmp_studies"):
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop(name, None)
    importlib.invalidate_caches()
    return importlib.import_module(name)


def test_adding_a_study_to_its_module_leaves_the_others_alone(tmp_path, monkeypatch):
    before = code_hash(_load(tmp_path, monkeypatch, STUDIES).StudyA)
    added = STUDIES + '''

def other_helper(x):
    return 2 * x


@dataclass(frozen=True)
class StudyB:
    def run(self):
        return other_helper(1)
'''
    mod = _load(tmp_path, monkeypatch, added)
    assert code_hash(mod.StudyA) == before
    # editing the helper StudyA calls is editing StudyA
    edited = _load(tmp_path, monkeypatch, STUDIES.replace("x + 1", "x + 2"))
    assert code_hash(edited.StudyA) != before
    # an explicit version overrides the source (asv's ``version``)
    pinned = _load(tmp_path, monkeypatch, STUDIES.replace("    n: int = 3", '    version = "1"\n    n: int = 3'))
    repinned = _load(tmp_path, monkeypatch, STUDIES.replace("    n: int = 3", '    version = "1"\n    n: int = 4')
                     .replace("x + 1", "x + 5"))
    assert code_hash(pinned.StudyA) == code_hash(repinned.StudyA)


def test_adding_a_method_leaves_every_other_sweep_version_alone(monkeypatch):
    from mskbench.bench import methods
    from mskbench.bench.methods.explicit import RK4
    from mskbench.bench.harness.suites import quick

    sweeps = [s for s in quick() if not hasattr(s, "run")]
    before = {s: sweep_version(s) for s in sweeps}

    class RK4Twice(RK4):
        """A new method of the RK4 family."""

    monkeypatch.setitem(methods.METHODS, "rk4_twice", RK4Twice)
    assert {s: sweep_version(s) for s in sweeps} == before


def test_study_versions_depend_on_their_definition():
    from mskbench.bench.studies.optimality import CostateStudy, KickStudy

    assert study_version(CostateStudy(meshes=(5, 10))) != study_version(CostateStudy(meshes=(5, 20)))
    assert study_version(KickStudy(grid_points=(10,))) != study_version(CostateStudy())


def test_a_sweep_version_is_its_definition_and_its_components_the_code():
    """Issue 29: the version holds the definition only (a changed step grid or scenario
    redefines; no source file is in it), and the components name, file by file, the code
    the cases ran."""
    from mskbench.bench.sweeps import Sweep

    s = Sweep("kick", "explicit", "rk4", (1e-3, 2e-3))
    assert sweep_version(Sweep("kick", "explicit", "rk4", (1e-3,))) != sweep_version(s)
    assert sweep_version(Sweep("kick", "explicit", "rk4", (1e-3, 2e-3), backend="vm")) != sweep_version(s)
    assert sweep_version(Sweep("kick", "explicit", "rk4", (1e-3, 2e-3))) == sweep_version(s)
    comp = sweep_components(s)
    for f in ("bench/methods/driver.c", "bench/methods/explicit.py", "bench/harness/engine.py",
              "formulations/problems/kick.py", "formulations/forms/builders.py"):
        assert f in comp and len(comp[f]) == 12, (f, comp.get(f))
    assert "bench/methods/driver.c" not in sweep_components(Sweep("kick", "explicit", "rk4", (1e-3,), backend="vm"))


def test_a_study_records_the_code_it_runs_and_its_regression_names_the_change(tmp_path):
    """Issue 43: a study's components are the files of the code it runs (its module and the
    project's modules it uses, transitively), recorded on its first row; a regression of one
    of its timings names the file that changed between the runs."""
    from mskbench.bench.results.compare import compare_runs
    from mskbench.bench.results.store import ResultRow, ResultsStore
    from mskbench.bench.results.versioning import study_components
    from mskbench.bench.studies.optimality import KickStudy

    comps = study_components(KickStudy(grid_points=(10,)))
    assert "bench/studies/optimality.py" in comps and "formulations/ocp/kick_time_optimal.py" in comps, comps
    assert any(f.startswith("formulations/collocation/") for f in comps), comps
    assert not any(f.startswith(("bench/harness/", "bench/commands/")) for f in comps), comps
    with ResultsStore(tmp_path / "r.sqlite") as store:
        runs = []
        for cpu, edit in ((1.0, ""), (2.5, "edited")):
            files = dict(comps, **({"formulations/ocp/kick_time_optimal.py": "0123456789ab"} if edit else {}))
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("kick_time_optimal/trapezoidal/N=10", "kick_time_optimal", "study",
                                           "KickStudy", {"study": "kick_time_optimal/KickStudy", "components": files},
                                           "cpu_s", cpu, "s", "ok", version="v", kind="study:kick")])
            runs.append(run)
        cmp = compare_runs(store, *runs, history=False)
    assert cmp.has_regression and "formulations/ocp/kick_time_optimal.py changed" in cmp.regressions["note"].iloc[0]
