"""The README and docs/ hold: every relative link leads to a file, every Python example runs,
the README's test command is what CI runs, and the README stays short enough to read."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)")
#: Examples that name a file of the reader's own (``MODEL.xml``) are not run.
PLACEHOLDER = re.compile(r"\bMODEL\b")


def _examples():
    for page in PAGES:
        for k, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S)):
            if not PLACEHOLDER.search(block):
                yield pytest.param(block, id=f"{page.relative_to(ROOT)}-{k}")


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_relative_links_lead_to_files(page):
    text = page.read_text()
    missing = [target for target, _ in LINK.findall(text)
               if "://" not in target and not (page.parent / target).exists()]
    assert not missing, f"{page.relative_to(ROOT)} links to missing files: {missing}"


#: A path the docs name: one of the packages' or the tests' files.
PATH = re.compile(r"\b(?:formulations|bench|reports|reference|tests)/[A-Za-z0-9_/]+\.(?:py|c|h|json)\b")


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_files_named_exist(page):
    """A file a page names exists (placeholders for the reader's own, ``NAME.py`` or
    ``my_problem.py``, aside): moving code does not leave the docs pointing at nothing."""
    named = set(PATH.findall(page.read_text()))
    missing = sorted(p for p in named if not (ROOT / p).exists() and not re.search(r"NAME|/my_", p))
    assert not missing, f"{page.relative_to(ROOT)} names files that do not exist: {missing}"


@pytest.mark.parametrize("code", list(_examples()))
def test_python_examples_run(code, tmp_path):
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_the_readme_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = next(line for line in readme.splitlines() if "pip install -e '.[test]'" in line).strip()
    assert command in ci, f"the README's test command {command!r} is not in .ci/run"


def test_the_readme_is_a_front_door():
    """About 250 lines, no measurement tables: numbers go to dated pages in docs/results/."""
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 300, len(lines)
    assert not [line for line in lines if re.search(r"\d+(\.\d+)? us\b", line)], "timings belong in docs/results/"
