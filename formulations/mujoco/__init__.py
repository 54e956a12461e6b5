"""The MuJoCo forms: the contract every MuJoCo form offers the integrators and step loops
(``base.py``), MJCF of a problem's skeleton (``mjcf.py``), the MuJoCo form of a built-in
problem (``builtin.py``, with ``mujoco_callbacks.c``) and of an imported MJCF model
(``imported.py``, with ``mujoco_tendon_callbacks.c``), each in a matched variant (our
muscles) and a native one (MuJoCo's muscles)."""
