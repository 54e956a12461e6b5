"""Notices: one line each time derived data on disk was found damaged and healed.

Caches (compiled libraries, path fits, certified references, linear-solver choices) are
verified before use; a bad entry is rebuilt and :func:`notice` records one line saying so.
The line goes to stderr at once (a worker's log) and is kept until :func:`drain`, which the
run engine calls to print it on the console.
"""

from __future__ import annotations

import sys

_PENDING: list[str] = []


def notice(text: str) -> None:
    """Record (and write to stderr) one line about healed derived data."""
    line = f"mskbench: {text}"
    _PENDING.append(line)
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def drain() -> list[str]:
    """The notices recorded since the last call, oldest first."""
    out = list(_PENDING)
    _PENDING.clear()
    return out
