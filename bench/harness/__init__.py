"""The harness: how a suite's items become stored results.

- ``options.py`` — :class:`RunOptions` and :class:`UsageError`;
- ``suites.py`` — the suites as data (``quick``, ``nightly``), problems from the catalog;
- ``selection.py`` — a suite narrowed by ``--problem``, ``--method``, ``--scenario``;
- ``console.py`` — what a run prints, and where the C libraries' output goes;
- ``executor.py`` — units (a case, or a whole study) in worker processes or on Dask;
- ``report.py`` — the report with the registries' colour order;
- ``engine.py`` — :func:`~bench.harness.engine.run`: references, kernels, units, summaries,
  the report, in that order.
"""
