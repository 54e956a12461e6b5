"""Every use of OpenSim, which cannot share a process with casadi: each worker is a script
run in its own process that imports only opensim, numpy and the standard library
(``model_worker.py``: a model's skeleton, muscles and dynamics; ``curves_worker.py``:
DeGrooteFregly2016Muscle's curves; ``id_worker.py``: the inverse-dynamics pipeline;
``moco_worker.py``: Moco runs), and the drivers on our side: running a worker
(``process.py``), an OpenSim model's skeleton as a rigid-body tree (``skeleton.py``) and
OpenSim's curves (``curves.py``)."""
