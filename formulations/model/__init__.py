"""What a problem is made of: :class:`~formulations.model.problem.Problem`, its actuators
and muscle paths (``problem.py``, the state layout is written there), polynomial paths with
their derivatives (``paths.py``), and scenarios, an initial state with an excitation
schedule (``scenario.py``)."""
