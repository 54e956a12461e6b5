"""Skeletons as CasADi expressions: planar open chains by Lagrange's equations
(``planar.py``), rigid-body trees in 3D by recursive Newton-Euler with MuJoCo's conventions
(``tree.py``), and trees with MuJoCo's joint couplings eliminated, with the one reader of
those couplings (``coupled.py``)."""
