"""A call run in a forked child process and killed past a wall-time limit.

For work that cannot be interrupted from Python (a SUNDIALS solve, an IPOPT solve, a whole
study run in the harness's own process): the child computes, pickles its result into a
pipe and leaves; the parent waits at most the limit, then kills it. POSIX only (``os.fork``).
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import time


def run_bounded(call, wall_limit: float, what: str = "a call that cannot be interrupted"):
    """``(call(), "ok", "")`` computed in a forked child, ``(None, "timeout", why)`` when it
    ran past ``wall_limit`` s of wall time (then killed; ``what`` says what ran there), and
    ``(None, "failed", why)`` when it raised or died. ``call()``'s result must pickle."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: compute, send, leave without running the parent's handlers
        code = 0
        try:
            os.close(r)
            payload = pickle.dumps(("ok", call()))
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            payload, code = pickle.dumps(("error", f"{type(exc).__name__}: {exc}")), 1
        try:
            with os.fdopen(w, "wb") as fh:
                fh.write(payload)
        finally:
            os._exit(code)
    os.close(w)
    chunks, deadline = [], time.monotonic() + wall_limit
    try:
        while True:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([r], [], [], max(left, 0.0))
            if not ready:
                os.kill(pid, signal.SIGKILL)
                return None, "timeout", f"over the time limit inside {what}: killed after {wall_limit:g} s wall"
            chunk = os.read(r, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(r)
        os.waitpid(pid, 0)
    if not chunks:
        return None, "failed", "the solver's process died without a result"
    kind, value = pickle.loads(b"".join(chunks))
    return (value, "ok", "") if kind == "ok" else (None, "failed", value)
