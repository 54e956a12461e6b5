"""The release batteries' shared parts: a check, its store rows, the headline, timing.

``mskbench validate --osim`` (:mod:`bench.validate.osim`) and ``--mjcf``
(:mod:`bench.validate.mjcf`) both answer "can this model be released?" with a list of
:class:`Check` verdicts in groups ordered by cost. This module holds what they share so the
two reports read alike: the store rows (:func:`check_rows`), the headline
(:func:`headline`), the skip of an expensive group whose prerequisite failed
(:func:`skipped`), and the wall time per group (:class:`GroupClock`). The HTML is
:mod:`reports.validation`.
"""

from __future__ import annotations

import math
import time
import traceback
from contextlib import contextmanager
from dataclasses import asdict, dataclass

from mskbench.reports.format import significant as fmt

from ..results.store import ResultRow


@dataclass
class Check:
    """One verdict of a battery."""

    group: str
    check: str
    subject: str
    value: float | None
    threshold: str
    unit: str
    passed: bool
    detail: str = ""
    skipped: bool = False
    inconclusive: bool = False

    def __post_init__(self):  # numpy scalars in, plain Python out (JSON, the store)
        self.passed = bool(self.passed)
        self.value = None if self.value is None else float(self.value)
        if self.inconclusive:  # not judged (our own reference missed its tolerance): no verdict
            self.passed = False

    @property
    def failed(self) -> bool:
        """A verdict against the model (an inconclusive check is not one)."""
        return not self.passed and not self.inconclusive

    @property
    def verdict(self) -> str:
        return "pass" if self.passed else ("inconclusive" if self.inconclusive else "FAIL")


def reason(c: Check) -> str:
    """One failing check as a line: subject, what, value against threshold, why."""
    # Where the detail already states the value (ranges, spans, curves), it is not repeated.
    value = "" if c.value is None or c.group in ("span", "fibers", "curves", "operating_range") or \
        c.threshold == "converged" else f" = {fmt(c.value)} (threshold {c.threshold})"
    return f"{c.subject}: {c.check}{value}: {c.detail}"


def skipped(group: str, what: str, because: list[Check]) -> Check:
    """The check standing for a group not run because a prerequisite failed."""
    names = ", ".join(sorted({f"{c.group} ({c.subject})" for c in because}))[:300]
    return Check(group, f"{what} (skipped)", "-", None, "ran", "", False,
                 f"skipped: prerequisite checks failed: {names}; run with --full to run it anyway",
                 skipped=True)


class GroupClock:
    """Wall time per check group (``with clock("fibers"): ...``), in the order run."""

    def __init__(self):
        self.wall_s: dict[str, float] = {}

    @contextmanager
    def __call__(self, group: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.wall_s[group] = self.wall_s.get(group, 0.0) + time.perf_counter() - start


def headline(title: str, checks: list[Check], groups, wall_s: dict | None = None) -> list[str]:
    """``title: PASS|FAIL (k/n checks pass)`` and one line per group with its failures."""
    failed = [c for c in checks if c.failed]
    open_ = [c for c in checks if c.inconclusive]
    word = "FAIL" if failed else ("INCONCLUSIVE" if open_ else "PASS")
    head = [f"{title}: {word} ({sum(c.passed for c in checks)}/{len(checks)} checks pass"
            + (f", {len(open_)} inconclusive" if open_ else "") + ")"]
    for g in groups:
        cs = [c for c in checks if c.group == g]
        if not cs:
            continue
        took = f" [{wall_s[g]:.1f} s]" if wall_s and g in wall_s else ""
        head.append(f"  {g}: {sum(c.passed for c in cs)}/{len(cs)} pass{took}" +
                    ("" if not any(c.failed for c in cs) else
                     " — failing: " + "; ".join(reason(c) for c in cs if c.failed)[:900]) +
                    ("" if not any(c.inconclusive for c in cs) else
                     " — inconclusive: " + "; ".join(reason(c) for c in cs if c.inconclusive)[:600]))
    return head


def check_rows(name: str, form: str, checks: list[Check]) -> list[ResultRow]:
    """One store row per check (suite ``validate``): metric = the check, method = its group."""
    return [ResultRow(case_id=f"validate/{name}/{c.group}/{c.subject}/{c.check}", problem=name,
                      form=form, method=c.group,
                      params={"threshold": c.threshold, "unit": c.unit, "passed": c.passed,
                              "detail": c.detail, "skipped": c.skipped, "inconclusive": c.inconclusive},
                      metric=c.check, value=c.value if c.value is None or math.isfinite(c.value) else None,
                      unit=c.unit or "1",
                      status="skipped" if c.skipped else ("not_converged" if c.inconclusive else
                                                          "ok" if c.value is not None else "failed"),
                      message=c.detail) for c in checks]


def checks_json(checks: list[Check]) -> list[dict]:
    return [asdict(c) for c in checks]


def guarded(checks: list, clock: GroupClock, group: str, fn, *args):
    """``fn(*args)`` timed as ``group``; an exception becomes a failed check of the group
    (appended to ``checks``) with its reason, and None is returned: a check that cannot
    run never ends the battery."""
    try:
        with clock(group):
            return fn(*args)
    except Exception as exc:  # noqa: BLE001 - every failure is a verdict
        checks.append(Check(group, f"{group} checks ran", "-", None, "ran", "", False,
                            f"{type(exc).__name__}: {exc}; {traceback.format_exc(limit=3)}"))
        return None
