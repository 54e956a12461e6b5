"""Optimal control problems built on the catalog's problems and solved by
:mod:`formulations.collocation`: paper 001's muscle redundancy problem in its four
formulations (``redundancy/``) and paper 002's time-optimal kick
(``kick_time_optimal.py``)."""
