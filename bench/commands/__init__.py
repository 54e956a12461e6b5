"""The commands of ``mskbench``, one module each (as asv's ``commands/``).

:data:`COMMANDS` lists every command by name, with its module and the one line ``mskbench
--help`` shows. A command module has ``add_arguments(parser)`` (its options, on the parser
the command line made for it) and ``run(args) -> int`` (its exit code; bad input raises
:class:`~bench.harness.options.UsageError`, exit 2). The commands check their input and
call the layers below (the engine, the results, the batteries). :mod:`bench.cli` imports
only the module of the command given, so that ``mskbench --help`` and a command's parser
load nothing of the rest. A new command is its module and one line here.
"""

from __future__ import annotations

from typing import NamedTuple


class Command(NamedTuple):
    """A command: its name, its module (imported when the command is run) and its help line."""

    name: str
    module: str
    help: str


#: The commands in the order ``mskbench --help`` lists them.
COMMANDS = (
    Command("run", "mskbench.bench.commands.run",
            "run a suite, append to DIR/results.sqlite, write DIR/report.html"),
    Command("import", "mskbench.bench.commands.import_model",
            "import an MJCF model as a problem (fits its path surrogates, finds its scenarios, registers it by name)"),
    Command("simulate", "mskbench.bench.commands.simulate", "one fixed-step simulation against the reference"),
    Command("compare", "mskbench.bench.commands.compare", "compare two runs; exit 1 on a regression"),
    Command("bisect", "mskbench.bench.commands.bisect", "find the commit that made one case worse (as asv find)"),
    Command("ingest", "mskbench.bench.commands.ingest", "store pytest-benchmark JSON as a run of suite 'micro'"),
    Command("export", "mskbench.bench.commands.export",
            "a run's tables (csv, latex, json), figures (pdf, svg) and versions"),
    Command("report", "mskbench.bench.commands.report", "(re)write DIR/report.html for a run"),
    Command("validate", "mskbench.bench.commands.validate",
            "validate a user's MuJoCo (--mjcf) or OpenSim (--osim) model"),
    Command("list", "mskbench.bench.commands.listing", "print problems, forms, methods, muscle models and suites"),
)
