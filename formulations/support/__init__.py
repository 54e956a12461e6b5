"""What every layer of formulations uses: where caches and data live (``cache.py``), the
one-line notices of healed derived data (``notices.py``), the external data directory
(``external.py``) and parameter validation (``validation.py``)."""
