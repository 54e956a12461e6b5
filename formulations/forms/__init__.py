"""Where a form is built: the explicit ODE and the implicit DAE of a problem as CasADi
Functions (``builders.py``), the implicit form's Jacobians assembled from the problem's
structure (``jacobians.py``), and what is solved on a form before a simulation: consistent
state derivatives (``consistent.py``), static equilibria (``equilibrium.py``) and the
default scenarios of imported models, paper 000's test at a level that keeps joints in
range (``default_scenarios.py``). The MuJoCo forms are in :mod:`formulations.mujoco`."""
