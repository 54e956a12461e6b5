"""MuJoCo's parse and compile errors in one line, with the fix where one is known."""

from __future__ import annotations

import re


_LENGTHRANGE = re.compile(r"[Ll]ength ?range computation did not converge in actuator (\d+)")
#: Most actuators :func:`length_range_hint` looks for past the first that fails.
MAX_NAMED = 12


def _failing_actuators(spec, first: int) -> list[int]:
    """Every actuator whose length-range search fails, from ``first`` (the one MuJoCo's
    compile stopped at): a copy of ``spec`` compiled again with each one found given a
    stand-in range kept by ``useexisting``, until it compiles or another error comes."""
    import mujoco

    found = [first]
    try:
        trial = spec.copy()
    except (AttributeError, ValueError):
        return found
    trial.compiler.LRopt.useexisting = True
    acts = list(trial.actuators)
    while len(found) < MAX_NAMED:
        for i in found:
            if 0 <= i < len(acts):
                acts[i].lengthrange = [0.0, 1.0]
        try:
            trial.compile()
        except ValueError as exc:
            m = _LENGTHRANGE.search(str(exc))
            if m and int(m.group(1)) not in found:
                found.append(int(m.group(1)))
                continue
        except mujoco.FatalError:  # pragma: no cover - a compile that MuJoCo aborts
            pass
        break
    return found


def length_range_hint(spec, message: str) -> str:
    """MuJoCo's "Lengthrange computation did not converge in actuator N" with the names of
    every actuator whose search fails (MuJoCo stops at the first: :func:`_failing_actuators`
    finds the others) and the fix (an explicit ``lengthrange`` on each, read with
    ``<compiler><lengthrange useexisting="true"/></compiler>``); other messages unchanged."""
    m = _LENGTHRANGE.search(message)
    if not m:
        return message
    acts = list(spec.actuators)
    names = [repr(acts[i].name) if 0 <= i < len(acts) and acts[i].name else f"number {i}"
             for i in _failing_actuators(spec, int(m.group(1)))]
    which = f"actuator {names[0]}" if len(names) == 1 else f"actuators {', '.join(names)}"
    return (f"MuJoCo's search for the length range of {which} did not converge ({message.splitlines()[0]}); "
            f"give {'that muscle' if len(names) == 1 else 'each of them'} an explicit lengthrange=\"MIN MAX\" (m) "
            f"and keep it with <compiler><lengthrange useexisting=\"true\"/></compiler>, or widen "
            f"<lengthrange timeconst/tolrange/inttotal>")


def mujoco_message(exc: Exception) -> str:
    """MuJoCo's parse or compile error in one line: ``"Error: X\nElement name 'a', id 1,
    line 1"`` -> ``"X (element name 'a', id 1, line 1)"``."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    head = re.sub(r"^(XML )?Error:\s*", "", lines[0])
    where = "; ".join(lines[1:])
    return f"{head} ({where[:1].lower()}{where[1:]})" if where else head
