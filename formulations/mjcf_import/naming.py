"""Problem names from file names: what CasADi's function names and the compiled libraries'
file names take."""

from __future__ import annotations

import re
import unicodedata


#: The longest problem name (it becomes part of generated C names and file names).
MAX_NAME = 64


_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*_?")


def identifier(stem: str) -> str:
    """A problem name from a file stem: ASCII letters, digits and single underscores,
    starting with a letter, at most :data:`MAX_NAME` characters (what CasADi's function
    names and the compiled libraries' file names take)."""
    ascii_stem = unicodedata.normalize("NFKD", stem).encode("ascii", "ignore").decode()
    s = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", ascii_stem)).strip("_")
    s = s if s and s[0].isalpha() else f"m_{s}".rstrip("_")
    return s[:MAX_NAME].rstrip("_")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a problem (None: it can; see :func:`identifier`)."""
    if len(name) > MAX_NAME:
        return f"is {len(name)} characters long; use at most {MAX_NAME}"
    if not _NAME.fullmatch(name):
        return ("must be ASCII letters, digits and single underscores, starting with a letter "
                f"(e.g. {identifier(name)!r})")
    return None
