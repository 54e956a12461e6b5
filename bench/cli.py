"""The ``mskbench`` command line.

    mskbench run [--suite quick] [--out DIR] [--problem NAME ...]
    mskbench simulate --problem NAME --method NAME --step H[,H...] [--form F] [--scenario S]
                      [--excitation E] [--out DIR]
    mskbench report [--out DIR] [--run RUN]
    mskbench validate --mjcf PATH [--budget DEG] [--scenario FILE] [--full] [--out DIR]
    mskbench validate --osim MODEL --ik IK.mot --grf GRF.xml --coordinates C [C ...]
                      [--muscles M ...] [--window T0 T1] [--intervals N] [--checks G,G]
    mskbench export [--out DIR] [--run RUN] [--format csv|latex|json] [--dest DIR]
    mskbench import PATH [--name NAME] [--tendon compliant|rigid] [--no-weld]
    mskbench list

Bad input (unknown names, a non-positive step, an excitation outside [0, 1], an
unwritable --out) is rejected before any work starts, with exit code 2. Each command is a
module of :mod:`bench.commands`.
"""

from __future__ import annotations

import argparse
import os
import sys

# Single-threaded BLAS before numpy/scipy load it: the systems here are small, and idle BLAS
# threads spinning between calls would count in the process CPU times we report.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from . import commands  # noqa: E402
from .harness.executor import route_mujoco_warnings  # noqa: E402
from .harness.options import UsageError  # noqa: E402
from .results.store import StoreError  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command of :data:`bench.commands.COMMANDS`."""
    ap = argparse.ArgumentParser(prog="mskbench", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for command in commands.COMMANDS:
        command.add_parser(sub)
        sub.choices[command.NAME].set_defaults(func=command.run)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    route_mujoco_warnings()  # not into MUJOCO_LOG.TXT in the working directory
    try:
        return args.func(args)
    except (UsageError, StoreError) as exc:  # bad input; a damaged, foreign, newer or locked store
        print(f"mskbench {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
