"""Release batteries: can this model be released? (``mskbench validate``).

- ``checks.py`` — what both batteries share: a :class:`~bench.validate.checks.Check`,
  its store rows, the headline, the wall time per group, a group that raises recorded as a
  failed check;
- ``osim.py`` — an OpenSim model and trial (``--osim``; OpenSim in a subprocess);
- ``mjcf.py`` — a MuJoCo model with the integrator and timestep it ships with (``--mjcf``).

Their pages are written by :mod:`reports.validation`.
"""
