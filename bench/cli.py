"""The ``mskbench`` command line.

    mskbench run [--suite quick] [--out DIR] [--problem NAME ...]
    mskbench simulate --problem NAME --method NAME --step H[,H...] [--form F] [--scenario S]
                      [--excitation E] [--out DIR]
    mskbench report [--out DIR] [--run RUN]
    mskbench validate --mjcf PATH [--budget DEG] [--scenario FILE] [--full] [--against OLD.xml] [--out DIR]
    mskbench validate --osim MODEL --ik IK.mot --grf GRF.xml --coordinates C [C ...]
                      [--muscles M ...] [--window T0 T1] [--intervals N] [--checks G,G]
    mskbench compare [--out DIR] [--baseline RUN] [--candidate RUN]
    mskbench bisect --case ID --good REV --bad REV [--repo DIR] [--out DIR]
    mskbench export [--out DIR] [--run RUN] [--format csv|latex|json] [--dest DIR]
    mskbench import PATH [--name NAME] [--muscle mujoco|degroote2016] [--tendon rigid|compliant] [--no-weld]
    mskbench list

Bad input (unknown names, a non-positive step, an excitation outside [0, 1], an
unwritable --out) is rejected before any work starts, with exit code 2. Each command is a
module of :mod:`bench.commands`; only the module of the command given is imported.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import signal
import sys

# Single-threaded BLAS before numpy/scipy load it: the systems here are small, and idle BLAS
# threads spinning between calls would count in the process CPU times we report.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from . import commands  # noqa: E402
from .harness.options import UsageError  # noqa: E402
from mskbench.formulations.support.cache import cache_root  # noqa: E402


DESCRIPTION = ("mskbench: a benchmark and verification suite for musculoskeletal simulation and optimal "
               "control.\nOne problem in three forms (explicit ODE, implicit DAE, MuJoCo), every integrator and "
               "transcription measured side by side.")
EPILOG = ("exit codes: 0 pass, 1 fail (a regression, an error, a failed check), 2 bad input, 3 inconclusive,\n"
          "130 interrupted. `mskbench COMMAND --help` for a command's options.")


def _command_given(argv) -> str | None:
    """The command named on the command line (its first word that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv=()) -> argparse.ArgumentParser:
    """The parser of every command of :data:`bench.commands.COMMANDS`; the options of the one
    named in ``argv`` (its module imported now: ``mskbench --help`` imports none)."""
    ap = argparse.ArgumentParser(prog="mskbench", description=DESCRIPTION, epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    given = _command_given(argv)
    for command in commands.COMMANDS:
        parser = sub.add_parser(command.name, help=command.help, description=command.help)
        if command.name == given:
            module = importlib.import_module(command.module)
            module.add_arguments(parser)
            parser.set_defaults(func=module.run)
    return ap


def _full(folder, room: int) -> bool:
    """Whether the filesystem holding ``folder`` (or its nearest existing parent) has less
    than ``room`` bytes free."""
    folder = os.path.abspath(folder)
    while not os.path.exists(folder) and os.path.dirname(folder) != folder:
        folder = os.path.dirname(folder)
    try:
        st = os.statvfs(folder)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < room


def _os_error(exc: OSError, args) -> str:
    """One line for an OSError that ends a command: the file (or, where the error names
    none, the command's directories on a full device), what happened, the fix."""
    from .results.store import SHM_ROOM, DiskFull  # deferred: the store loads pandas; --help does not

    if isinstance(exc, DiskFull):
        return str(exc)
    where = f"{exc.filename}: " if exc.filename else ""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        if not where:
            places = [p for p in (getattr(args, "out", None), getattr(args, "dest", None), str(cache_root()))
                      if p and _full(p, SHM_ROOM)]
            where = f"{', '.join(dict.fromkeys(places))}: " if places else ""
        return f"{where}no space left on the device; free space there or choose another --out directory"
    return f"{where}{exc.strerror or exc}"


def _terminate(signum, frame):
    raise KeyboardInterrupt  # SIGTERM stops a run as Ctrl-C does: its workers with it


def _empty_values(args) -> list[str]:
    """The options given an empty value (``--timeout ''``): refused, never taken as absent."""
    out = []
    for dest, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        if any(isinstance(v, str) and not v.strip() for v in values):
            out.append(dest.upper() if dest == "path" else "--" + dest.replace("_", "-"))
    return out


def main(argv=None) -> int:
    """Run one command; the exit code: 0, 1 (a failed run or check), 2 (bad input), 3 (an
    inconclusive run or check), 130 (interrupted)."""
    args = build_parser(sys.argv[1:] if argv is None else argv).parse_args(argv)
    # deferred: after parsing, so that --help and a bad command line load nothing heavy
    from .harness.engine import RunInterrupted
    from .harness.executor import route_mujoco_warnings  # deferred: as above
    from .results.store import StoreError  # deferred: as above

    route_mujoco_warnings()  # not into MUJOCO_LOG.TXT in the working directory
    previous = signal.signal(signal.SIGTERM, _terminate) if argv is None else None
    try:
        empty = _empty_values(args)
        if empty:
            raise UsageError(f"{', '.join(empty)}: an empty value; give a value or drop the option")
        return args.func(args)
    except (UsageError, StoreError) as exc:  # bad input; a damaged, foreign, newer or locked store
        print(f"mskbench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except RunInterrupted as exc:
        print(f"mskbench {args.command}: interrupted; every case run {exc.run_id} finished is stored: finish it "
              f"with the same command and --resume {exc.run_id}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"mskbench {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`mskbench list | head`): nothing to say
        sys.stderr.close()
        return 0
    except OSError as exc:  # a full disk, a file that cannot be written: one line, a failed run
        print(f"mskbench {args.command}: error: {_os_error(exc, args)}", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
