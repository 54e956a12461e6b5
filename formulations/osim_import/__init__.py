"""OpenSim models as written into the forms (issue 41): the skeleton comes from
:mod:`formulations.opensim.skeleton`, the muscle paths' surrogates from :mod:`.paths`."""
