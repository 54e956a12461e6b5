"""``mskbench bisect --case ID --good REV --bad REV``: the first commit that made one case
worse (as ``asv find``).

Each commit measured is checked out as a git worktree of the repository (``--repo``,
default this checkout) with its own kernel cache, and the case's sweep is run there at
that one step (``mskbench simulate`` of that commit's code, in a subprocess) into one
store; each run is judged against the good commit's by the compare's rules
(:mod:`bench.results.compare`: a timing beyond the factor with separated samples, an
error that rose, a status that turned bad). Binary search over the commits between the
two (``git rev-list --ancestry-path``) finds the first one judged worse.

Under load a single measurement misleads (issue 43: a real 1.7-1.9x slowdown went unfound
2 times in 3 at load 2), so the ends are measured again first and the search starts only
when they differ beyond the noise; each commit is judged against the good commit measured
right beside it, by the majority of two or three trials where the verdict rests on
timings (:class:`_Judge`).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from ..harness.options import UsageError
from ..results.compare import compare_runs, is_timing
from ..results.environment import CHECKOUT
from ..results.store import ResultsStore


#: A case id of a fixed-step sweep: problem/scenario/form[-variant]/method/h=step.
_CASE = re.compile(r"(?P<problem>[^/]+)/(?P<scenario>[^/]+)/(?P<form>explicit|implicit|mujoco-matched|"
                   r"mujoco-native)/(?P<method>[^/]+)/h=(?P<step>[0-9.eE+-]+)")


def add_arguments(b) -> None:
    b.add_argument("--case", required=True, help="a fixed-step case id, e.g. kick/ramp/explicit/rk4/h=0.001")
    b.add_argument("--good", required=True, help="a commit where the case is as it should be")
    b.add_argument("--bad", required=True, help="a later commit where it is worse")
    b.add_argument("--repo", default=None, help="the git repository (default: this mskbench checkout)")
    b.add_argument("--out", default=None, help="work directory (worktrees, caches, the store; default: a "
                                               "new temporary directory, kept and printed)")
    b.add_argument("--backend", default=None, help="compiled or vm (default: as simulate)")


def parse_case(case_id: str) -> dict:
    m = _CASE.fullmatch(case_id)
    if not m:
        raise UsageError(f"--case {case_id!r} is not a fixed-step case id; expected "
                         f"PROBLEM/SCENARIO/FORM/METHOD/h=STEP (FORM explicit, implicit, mujoco-matched "
                         f"or mujoco-native), as `mskbench compare` lists them")
    d = m.groupdict()
    form, _, variant = d["form"].partition("-")
    return dict(d, form=form, variant=variant or None)


def _git(root: Path, *args, check=True) -> str:
    proc = subprocess.run(["git", "--no-optional-locks", "-C", str(root), *args], capture_output=True, text=True,
                          timeout=120)
    if check and proc.returncode != 0:
        raise UsageError(f"git {' '.join(args)} in {root}: {proc.stderr.strip() or proc.stdout.strip()}")
    return proc.stdout.strip()


def resolve(root: Path, arg: str, rev: str) -> str:
    """The full commit of ``rev`` in ``root``; a UsageError naming ``arg`` otherwise."""
    if rev.endswith("+dirty"):
        raise UsageError(f"{arg} {rev!r} is a run of uncommitted changes: they cannot be checked out; commit "
                         f"them and give that commit, or give the commit before them ({rev[:-6]})")
    proc = subprocess.run(["git", "--no-optional-locks", "-C", str(root), "rev-parse", "--verify", "--quiet",
                           f"{rev}^{{commit}}"], capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise UsageError(f"{arg} {rev!r} is not a commit of {root} (unknown or unreachable revision); give a "
                         f"commit id or branch that `git log` shows there")
    return proc.stdout.strip()


def source_tree_cli(tree: Path) -> tuple[list[str], str]:
    """(the command that runs the ``mskbench`` CLI of the source tree ``tree``, the
    ``PYTHONPATH`` it needs), for a tree of either layout: its code imported as
    ``mskbench.bench`` (``tree`` must then be a folder named ``mskbench``, whose parent goes
    on the path) or, in commits before the packages were installed under that name, as
    top-level ``bench``."""
    if "mskbench." in (tree / "bench" / "cli.py").read_text():
        if tree.name != "mskbench":
            raise ValueError(f"{tree}: a source tree of mskbench.* must be a folder named mskbench")
        return [sys.executable, "-m", "mskbench.bench.cli"], str(tree.parent)
    return [sys.executable, "-m", "bench.cli"], str(tree)


def _measure(root: Path, work: Path, commit: str, case: dict, backend: str | None) -> str:
    """Run the case's sweep at its step at ``commit`` (a worktree with its own kernel
    cache) into ``work/results.sqlite``; the run id."""
    tree = work / f"tree-{commit[:12]}" / "mskbench"
    if not tree.exists():
        _git(root, "worktree", "add", "--detach", str(tree), commit)
    cli, path = source_tree_cli(tree)
    env = dict(os.environ, PYTHONPATH=path, MSKBENCH_CACHE=str(work / f"cache-{commit[:12]}"))
    cmd = [*cli, "simulate", "--problem", case["problem"], "--scenario", case["scenario"], "--form", case["form"],
           "--method", case["method"], "--step", case["step"], "--out", str(work / "store")]
    if case["variant"]:
        cmd += ["--variant", case["variant"]]
    if backend:
        cmd += ["--backend", backend]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tree, env=env, timeout=3600)
    finally:
        _git(root, "worktree", "remove", "--force", str(tree), check=False)
    if proc.returncode not in (0, 1, 3):  # 1 and 3: a run whose verdict is FAIL or INCONCLUSIVE, judged below
        raise UsageError(f"the case does not run at {commit[:12]}: {(proc.stderr or proc.stdout).strip()[-600:]}")
    with ResultsStore(work / "store" / "results.sqlite", readonly=True) as store:
        return store.latest_run()


def _worse(work: Path, good_run: str, run: str, case_id: str) -> tuple[bool, str, bool]:
    """(worse, why, by timing alone) of ``run`` against ``good_run`` for the case."""
    with ResultsStore(work / "store" / "results.sqlite", readonly=True) as store:
        cmp = compare_runs(store, good_run, run, history=False)
    t = cmp.table[cmp.table["case_id"] == case_id]
    # Two commits measured side by side, the order alternating and the verdict a majority of
    # trials: a timing the compare leaves unjudged as disturbed (one of the two had less of
    # a CPU than the other) is judged here by its calibrated ratio and rank test alone.
    slow = (t["verdict"] == "disturbed") & (t["ratio"] > cmp.settings["threshold"]) & \
        (t["p_value"] <= cmp.settings["alpha"])
    reg = t[(t["verdict"] == "regression") | slow]
    if len(reg):
        why = "; ".join(f"{r.metric} {r.note}" for r in reg.itertuples())
        return True, why, bool(reg["metric"].map(is_timing).all())
    per_step = t[t["metric"] == "cpu_s_per_step"]
    return False, (f"cpu_s_per_step x{per_step['ratio'].iloc[0]:.2f}" if len(per_step) and
                   per_step["ratio"].iloc[0] == per_step["ratio"].iloc[0] else "no regression"), False


#: Trials of a commit against the good one when the verdict rests on timings: two, and a
#: third to break a tie.
TRIALS = 3


class _Judge:
    """Judges commits against the good one. Timings are judged against a measurement of
    the good commit taken right beside the commit's (the order alternating), so that load
    that comes and goes on the machine falls on both alike; a verdict that rests on
    timings is the majority of two trials, or of three when two disagree. A verdict that
    rests on accuracy or a status (deterministic) needs one trial."""

    def __init__(self, root, work, good, case, backend, case_id):
        self.root, self.work, self.good, self.case, self.backend, self.case_id = \
            root, work, good, case, backend, case_id
        self.timed = True  # until the ends show a difference that is not a timing's
        self.trials = 0
        self.good_run = None

    def trial(self, commit: str) -> tuple[bool, str, bool]:
        self.trials += 1
        if not self.timed and self.good_run:  # a deterministic difference: one good run serves
            return _worse(self.work, self.good_run, _measure(self.root, self.work, commit, self.case, self.backend),
                          self.case_id)
        pair = (self.good, commit) if self.trials % 2 else (commit, self.good)
        runs = {c: _measure(self.root, self.work, c, self.case, self.backend) for c in pair}
        self.good_run = runs[self.good]
        return _worse(self.work, runs[self.good], runs[commit], self.case_id)

    def __call__(self, commit: str) -> tuple[bool, str, int]:
        """(worse, why, trials) of ``commit``."""
        results = [self.trial(commit)]
        if results[0][0] and not results[0][2]:
            return True, results[0][1], 1  # an accuracy or status regression: deterministic
        if not self.timed:
            return results[0][0], results[0][1], 1
        results.append(self.trial(commit))
        if results[0][0] != results[1][0]:
            results.append(self.trial(commit))
        worse = sum(r[0] for r in results) * 2 > len(results)
        why = next(r[1] for r in results if r[0] == worse)
        return worse, why, len(results)


def run(args) -> int:
    case = parse_case(args.case)
    root = Path(args.repo or CHECKOUT).resolve()
    if not (root / ".git").exists():
        raise UsageError(f"--repo {root}: not a git checkout; bisect checks out commits of a repository")
    good, bad = resolve(root, "--good", args.good), resolve(root, "--bad", args.bad)
    if good == bad or subprocess.run(["git", "-C", str(root), "merge-base", "--is-ancestor", good, bad],
                                     capture_output=True).returncode != 0:
        raise UsageError(f"--good {args.good} must be an earlier commit than --bad {args.bad} on its history "
                         f"(git merge-base --is-ancestor)")
    commits = _git(root, "rev-list", "--reverse", "--ancestry-path", f"{good}..{bad}").split()
    work = Path(args.out).resolve() if args.out else Path(tempfile.mkdtemp(prefix="mskbench-bisect-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"bisect {args.case}: {len(commits)} commits after {good[:12]} up to {bad[:12]}; work in {work}",
          flush=True)
    judge_commit = _Judge(root, work, good, case, args.backend, args.case)
    seen = {}

    def judge(i: int) -> bool:
        if i not in seen:
            seen[i] = judge_commit(commits[i])
            print(f"  {commits[i][:12]} {_git(root, 'log', '-1', '--format=%s', commits[i])[:60]}: "
                  f"{'worse' if seen[i][0] else 'as good'} ({seen[i][1]}"
                  f"{f'; {seen[i][2]} trials' if seen[i][2] > 1 else ''})", flush=True)
        return seen[i][0]

    # The ends first, each trial measuring both: a search starts only from ends that differ
    # beyond the noise (the majority of the trials says so).
    worse, why, trials = judge_commit(commits[-1])
    seen[len(commits) - 1] = (worse, why, trials)
    print(f"  ends: {bad[:12]} is {'worse' if worse else 'not worse'} than {good[:12]} ({why}; {trials} "
          f"trial(s) of both)", flush=True)
    if not worse:
        print(f"the case is not worse at {bad[:12]} than at {good[:12]} beyond the noise: nothing to find")
        return 1
    judge_commit.timed = trials > 1
    lo, hi = -1, len(commits) - 1  # commits[lo] judged as good (-1: the good commit), commits[hi] worse
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if judge(mid):
            hi = mid
        else:
            lo = mid
    first = commits[hi]
    print(f"first bad commit: {first[:12]} {_git(root, 'log', '-1', '--format=%s', first)} "
          f"({seen[hi][1]}); the runs are in {work / 'store'}")
    return 0
