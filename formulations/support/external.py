"""External data: where the models and trials that are not part of mskbench are found.

Problems built from files (MyoSuite's models, the OpenSim gait models and trials) read
them from a data directory: the ``--data`` argument, else ``$MSKBENCH_DATA``. Without it
they raise :class:`DataUnavailable`, which the suites record as skipped cases with the
reason, never as failures.
"""

from __future__ import annotations

import os

DATA_ENV = "MSKBENCH_DATA"


class DataUnavailable(RuntimeError):
    """A problem's external data are not available (no data directory, or files missing)."""


def data_directory(explicit: str | None = None) -> str | None:
    """The external data directory: ``explicit``, else ``$MSKBENCH_DATA``, else None."""
    return explicit or os.environ.get(DATA_ENV) or None
