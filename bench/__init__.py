"""Benchmarks, integrators, suites, the runner, the results store and the CLI."""
