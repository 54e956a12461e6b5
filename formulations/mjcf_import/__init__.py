"""Any MJCF musculoskeletal model as a mskbench problem (:func:`import_mjcf`; the steps are
written in :mod:`formulations.mjcf_import.importer`)."""

from .importer import ImportedProblem, import_mjcf
from .options import ImportOptions, MJCFImportError

__all__ = ["ImportOptions", "ImportedProblem", "MJCFImportError", "import_mjcf"]
