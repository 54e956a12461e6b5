"""MuJoCo's parse and compile errors in one line, with the fix where one is known."""

from __future__ import annotations

import re


def length_range_hint(spec, message: str) -> str:
    """MuJoCo's "Lengthrange computation did not converge in actuator N" with the actuator's
    name and the fix (an explicit ``lengthrange`` on it, read with ``<compiler><lengthrange
    useexisting="true"/></compiler>``); other messages unchanged."""
    m = re.search(r"[Ll]ength ?range computation did not converge in actuator (\d+)", message)
    if not m:
        return message
    i = int(m.group(1))
    acts = list(spec.actuators)
    name = acts[i].name if 0 <= i < len(acts) and acts[i].name else f"number {i}"
    return (f"MuJoCo's search for the length range of actuator {name!r} did not converge ({message}); give "
            f"that muscle an explicit lengthrange=\"MIN MAX\" (m) and keep it with <compiler><lengthrange "
            f"useexisting=\"true\"/></compiler>, or widen <lengthrange timeconst/tolrange/inttotal>")


def mujoco_message(exc: Exception) -> str:
    """MuJoCo's parse or compile error in one line: ``"Error: X\nElement name 'a', id 1,
    line 1"`` -> ``"X (element name 'a', id 1, line 1)"``."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    head = re.sub(r"^(XML )?Error:\s*", "", lines[0])
    where = "; ".join(lines[1:])
    return f"{head} ({where[:1].lower()}{where[1:]})" if where else head
