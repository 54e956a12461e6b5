"""The commands of ``mskbench``, one module each (as asv's ``commands/``).

A command module has ``NAME`` and ``HELP``, ``add_parser(subparsers)`` (its arguments) and
``run(args) -> int`` (its exit code; bad input raises
:class:`~bench.harness.options.UsageError`, exit 2). The commands check their input and
call the layers below (the engine, the results, the batteries); :mod:`bench.cli` builds the
parser from :data:`COMMANDS`. A new command is its module and one line here.
"""

from . import bisect, compare, export, import_model, ingest, listing, report, run, simulate, validate

#: The commands in the order ``mskbench --help`` lists them.
COMMANDS = (run, import_model, simulate, compare, bisect, ingest, export, report, validate, listing)
