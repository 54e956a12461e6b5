"""How an MJCF model is imported (:class:`ImportOptions`), and the import's error."""

from __future__ import annotations

from dataclasses import dataclass


IMPORT_FORMAT = 5


class MJCFImportError(ValueError):
    """An MJCF model cannot be imported; the message names the file, the element and the fix."""


@dataclass(frozen=True)
class ImportOptions:
    """How an MJCF model is imported (see module docstring).

    Attributes
    ----------
    muscle : {"mujoco", "degroote2016"}
        ``mujoco`` (the default): MuJoCo's own muscle model, exactly as the file has it
        (:mod:`formulations.muscles.mujoco_muscle`; rigid tendons): the forms integrate
        the user's model. ``degroote2016``: each muscle mapped onto a De Groote 2016 muscle
        (:func:`map_muscle`), for the papers' reformulations, with rigid or compliant tendons.
    tendon : {"compliant", "rigid"} or None
        None: ``rigid`` for MuJoCo's muscles (they have no other), ``compliant`` for De
        Groote's.
    weld_free_joints : bool
        Weld floating bases (a ``free`` joint, or a root body's slide/hinge/ball joints
        giving it translation: :func:`floating_roots`) where the file places them;
        otherwise they are refused.
    path_degree : int
        Highest total degree of the path polynomials (each muscle's is chosen by
        validation error, :func:`fit_paths`).
    fit_postures, test_postures : int
        Random postures for fitting (0: 40 per polynomial term of the widest muscle, at
        least 600) and for the held-out errors.
    fiber_damping : float
        Normalised fiber damping of the compliant muscles (as ``stiff_arm``: the explicit
        form then needs no activation guard and equals the implicit one).
    limit_time_constant : float
        T of the joint-limit torques, s.
    seed : int
    edge_share : float
        Share of the fitting postures drawn on the edges and corners of the ranges
        (:func:`~formulations.mjcf_import.fitting.edge_postures`) rather than inside them:
        0.1, because none left a hand that rests on its limits twice as far off, and more
        raised Arm26's error and lost the hand's passive equilibrium
        (docs/results/2026-12-21-model-form-errors.md).
    """

    muscle: str = "mujoco"
    tendon: str | None = None
    weld_free_joints: bool = True
    path_degree: int = 6
    fit_postures: int = 0
    test_postures: int = 300
    fiber_damping: float = 0.01
    limit_time_constant: float = 0.02
    seed: int = 0
    edge_share: float = 0.1

    def __post_init__(self):
        if self.muscle not in MUSCLE_MODELS:
            raise ValueError(f"ImportOptions.muscle must be one of {', '.join(map(repr, MUSCLE_MODELS))}, "
                             f"got {self.muscle!r}")
        if self.tendon is None:
            object.__setattr__(self, "tendon", "rigid" if self.muscle == "mujoco" else "compliant")
        if self.tendon not in ("compliant", "rigid"):
            raise ValueError(f"ImportOptions.tendon must be 'compliant' or 'rigid', got {self.tendon!r}")
        if self.muscle == "mujoco" and self.tendon != "rigid":
            raise ValueError("ImportOptions: MuJoCo's muscles have rigid tendons (tendon='compliant' "
                             "needs muscle='degroote2016': --muscle degroote2016 --tendon compliant)")
        if not (isinstance(self.path_degree, int) and 1 <= self.path_degree <= 6):
            raise ValueError(f"ImportOptions.path_degree must be an integer in 1..6, got {self.path_degree!r}")
        for name in ("test_postures", "fit_postures"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"ImportOptions.{name} must be a whole number >= 0, got {v!r}")
        if not (isinstance(self.edge_share, (int, float)) and 0 <= self.edge_share < 1):
            raise ValueError(f"ImportOptions.edge_share must be in [0, 1), got {self.edge_share!r}")
        if not self.limit_time_constant > 0 or not self.fiber_damping >= 0:
            raise ValueError("ImportOptions.limit_time_constant must be > 0 and fiber_damping >= 0")


#: Muscle models an import can give the forms (:attr:`ImportOptions.muscle`).
MUSCLE_MODELS = ("mujoco", "degroote2016")
