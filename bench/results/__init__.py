"""The results store, comparisons, versions and environment records."""
