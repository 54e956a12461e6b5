"""Problem definitions: each module is one problem's single source of truth.

- :mod:`~formulations.problems.kick` — paper 002's 2-DOF 5-muscle kicking leg.
- :mod:`~formulations.problems.kick_compliant` — the same leg with compliant De Groote muscles.
- :mod:`~formulations.problems.single_mtu` — one De Groote muscle-tendon unit on a hinge.
- :mod:`~formulations.problems.stiff_arm` — a planar arm-shoulder chain as stiff as paper 000's.
- :mod:`~formulations.problems.chain` — a scalable family (``chain_n<N>_m<M>``: N segments,
  M muscles per joint), built as MJCF and imported like a user's model.
- :mod:`~formulations.problems.myosuite` — MyoSuite's models by name (``myoelbow``,
  ``myohand``, ``myoarm``, ``myolegs``; they need ``--data``).

A module defines its problem (a ``build() -> Problem`` from :mod:`formulations.model.problem`'s
types) and nothing else: the names are given in :mod:`formulations.catalog`, which also
builds and caches the forms. Add a problem by writing its module and one line in
:data:`formulations.catalog.PROBLEMS`.
"""
