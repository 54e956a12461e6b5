"""An OpenSim model file checked before OpenSim reads it.

OpenSim's XML reader is handed only files whose prolog declares no entities: a document
type declaration with an internal subset of ``<!ENTITY`` declarations (the "billion
laughs" expansion) or an external identifier (``SYSTEM``/``PUBLIC``: a file or URL read
in) is refused naming the file, without anything being expanded or fetched. The check reads
the bytes before the root element and parses nothing.
"""

from __future__ import annotations

import os
import re


class OpenSimFileError(ValueError):
    """An OpenSim model file that is refused before OpenSim reads it (named in the message)."""


#: How much of the file's start is read to find its root element (the prolog is short).
PROLOG_BYTES = 1 << 16

_ROOT = re.compile(rb"<(?![?!])")       # the first tag that is no declaration or comment
_DOCTYPE = re.compile(rb"<!DOCTYPE", re.IGNORECASE)


def check_osim_file(path) -> str:
    """The absolute path of an existing, readable model file with no entity declarations.

    Raises ``FileNotFoundError`` (no such file) or :class:`OpenSimFileError` (not a file,
    unreadable, or a DOCTYPE that declares entities or names an external document)."""
    path = os.path.abspath(os.fspath(path))
    if not os.path.exists(path):
        raise FileNotFoundError(f"OpenSim model {path!r} does not exist")
    if not os.path.isfile(path):
        raise OpenSimFileError(f"OpenSim model {path!r} is not a file; give the .osim file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(PROLOG_BYTES)
    except OSError as exc:
        raise OpenSimFileError(f"OpenSim model {path!r} cannot be read ({exc.strerror})") from None
    # comments may hold anything: drop them before looking for the root
    prolog = re.sub(rb"<!--.*?-->", b"", head, flags=re.DOTALL)
    root = _ROOT.search(prolog)
    prolog = prolog[:root.start()] if root else prolog
    doctype = _DOCTYPE.search(prolog)
    if doctype:
        decl = prolog[doctype.start():]
        if b"<!ENTITY" in decl.upper() or re.search(rb"\b(SYSTEM|PUBLIC)\b", decl):
            raise OpenSimFileError(
                f"OpenSim model {path!r}: its DOCTYPE declares entities or an external document; "
                f"refused without expanding or fetching them (an OpenSim model needs no DOCTYPE: "
                f"remove it)")
    return path
