"""What a run prints, and where the C libraries' output goes.

A run's console is one of

- a **terminal**: a single progress line, rewritten in place (done / total, elapsed, ETA,
  the unit that finished last), between a few permanent lines (the run, the phases that
  take time, the result);
- **not a terminal** (cron, CI, a pipe): one line per finished sweep or study, and the
  same permanent lines;
- ``--verbose``: one line per case, and the C libraries' own output (MuJoCo's warnings,
  CasADi's, IPOPT's banner) where it is printed;
- ``--quiet``: nothing.

Except with ``--verbose``, everything the C libraries (and Python's warnings) write to
the process's stdout and stderr -- in the main process and in every worker -- goes to the
run's log file, ``<out>/logs/<run id>.log``, each unit's output under a line naming it
(:func:`capture_fds`; workers: :func:`bench.harness.executor.init_process`). Nothing is lost and
nothing of it reaches the console.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time


def _clock(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Console:
    """Progress output of one run (see the module docstring); ``mode`` is ``auto``
    (terminal or not, from ``stream``), ``verbose`` or ``quiet``."""

    def __init__(self, stream=None, mode: str = "auto"):
        self.stream = stream if stream is not None else sys.stdout
        if mode not in ("auto", "verbose", "quiet"):
            raise ValueError(f"console mode must be auto, verbose or quiet, got {mode!r}")
        self.mode = mode
        try:
            self.tty = mode == "auto" and self.stream.isatty()
        except (AttributeError, ValueError):
            self.tty = False
        self._live = False
        self._width = 0
        self.start = time.perf_counter()

    @property
    def verbose(self) -> bool:
        return self.mode == "verbose"

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()  # progress must reach a redirected log as it happens
        except (OSError, ValueError):
            pass

    def _clear(self) -> None:
        if self._live:
            self._write("\r" + " " * self._width + "\r")
            self._live = False

    def line(self, text: str) -> None:
        """A permanent line (every mode but quiet)."""
        if self.mode == "quiet":
            return
        self._clear()
        self._write(text + "\n")

    def detail(self, text: str) -> None:
        """A line only ``--verbose`` prints (one per case)."""
        if self.verbose:
            self.line(text)

    def unit_done(self, text: str) -> None:
        """A finished sweep or study: its own line off a terminal (or verbose), on a
        terminal only the progress line shows it."""
        if self.mode == "quiet" or self.tty:
            return
        self.line(text)

    def progress(self, done: int, total: int, current: str = "") -> None:
        """Rewrite the progress line (terminal only)."""
        if not self.tty:
            return
        elapsed = time.perf_counter() - self.start
        eta = f", ETA {_clock(elapsed / done * (total - done))}" if 0 < done < total else ""
        text = f"[{done}/{total}] {_clock(elapsed)} elapsed{eta}" + (f" - {current}" if current else "")
        try:
            cols = os.get_terminal_size(self.stream.fileno()).columns
        except (OSError, ValueError, AttributeError):
            cols = 0
        text = text[:(cols if cols > 20 else 100) - 1]
        self._clear()
        self._write(text)
        self._live, self._width = True, len(text)

    def close(self) -> None:
        self._clear()


@contextlib.contextmanager
def capture_fds(path: str | None):
    """Send this process's file descriptors 1 and 2 (what C libraries and Python print)
    to the file ``path`` (appended) for the block, and yield a text stream on the former
    stdout for the console. ``path`` None: nothing is redirected; yields ``sys.stdout``."""
    if path is None:
        yield sys.stdout
        return
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    term = os.fdopen(os.dup(saved[0]), "w", buffering=1)
    isatty = os.isatty(saved[0])
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
        term.isatty = lambda: isatty  # the console asks the stream it writes to
        yield term
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for f in saved:
            os.close(f)
        term.close()


def mark(label: str) -> None:
    """Write a line naming the unit whose output follows to fd 1 (the log)."""
    try:
        sys.stdout.flush()
        os.write(1, f"\n== {label} ==\n".encode())
    except OSError:
        pass
