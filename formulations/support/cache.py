"""Where mskbench keeps what it derives (caches) and what it records for the user (data).

**Caches** can be deleted at any time; everything in them is rebuilt, and everything read
from them is checked first (:mod:`formulations.support.notices`). Their root is
``$MSKBENCH_CACHE`` if set, else ``$XDG_CACHE_HOME/mskbench`` (default
``~/.cache/mskbench``), with one folder per cache (:data:`CACHES`).

**Data** is what cannot be rebuilt: the registry of the models a user imported
(``mskbench import``). It lives in ``$XDG_DATA_HOME/mskbench`` (default
``~/.local/share/mskbench``), so that clearing caches never loses it.

:func:`check_cache_root` and :func:`check_data_home` refuse a location that is not a
writable directory (a file, ``/dev/null``, read-only), naming the variable and the fix.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Every cache under the root: its folder, and what it holds.
CACHES = {
    "kernels": "compiled libraries: a form's kernels, the C step loops, MuJoCo callbacks, compiled NLPs "
               "(formulations.kernels.compiler), with each library's linear-solver choice",
    "imports": "path fits of imported MJCF models (formulations.mjcf_import.fit_cache)",
    "models": "MJCF files written in code: the chain family (formulations.problems.chain)",
    "myo_sim": "MyoSuite's models composed from the myo-sim package (formulations.problems.myosuite)",
    "das3": "DAS3's passive equilibria (formulations.problems.das3)",
    "opensim_models": "OpenSim models read by OpenSim in a subprocess (formulations.opensim.skeleton)",
}


class CacheUnavailable(ValueError):
    """The cache or data directory cannot be used; the message names it and the fix."""


def cache_root() -> Path:
    """The root of mskbench's caches: ``$MSKBENCH_CACHE``, else ``$XDG_CACHE_HOME/mskbench``
    (default ``~/.cache/mskbench``)."""
    root = os.environ.get("MSKBENCH_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(xdg) / "mskbench"


def cache_directory(name: str = "kernels") -> Path:
    """The folder of the cache ``name`` (a key of :data:`CACHES`) under :func:`cache_root`."""
    if name not in CACHES:
        raise ValueError(f"no cache named {name!r}; the caches are {', '.join(CACHES)}")
    return cache_root() / name


def _check_directory(root: Path, source: str, fix: str) -> Path:
    if root.exists() and not root.is_dir():
        raise CacheUnavailable(f"{source} {str(root)!r} is not a directory; {fix}")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CacheUnavailable(f"{source} {str(root)!r} cannot be created ({exc.strerror or exc}); {fix}") from None
    if not os.access(root, os.W_OK | os.X_OK):
        raise CacheUnavailable(f"{source} {str(root)!r} is not writable; {fix}")
    return root


def check_cache_root() -> Path:
    """The cache root, created if missing; :class:`CacheUnavailable` naming the variable and
    the fix when it is not a directory this user can write (a file, ``/dev/null``, read-only)."""
    source = "MSKBENCH_CACHE" if os.environ.get("MSKBENCH_CACHE") else "the cache directory"
    return _check_directory(cache_root(), source, "set MSKBENCH_CACHE to a directory you can write to (or unset "
                                                  "it to use ~/.cache/mskbench)")


def data_home() -> Path:
    """mskbench's data directory: ``$XDG_DATA_HOME/mskbench`` (default
    ``~/.local/share/mskbench``)."""
    xdg = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(xdg) / "mskbench"


def check_data_home() -> Path:
    """The data directory, created if missing; :class:`CacheUnavailable` naming the variable
    and the fix when it cannot be written."""
    source = "XDG_DATA_HOME's mskbench folder" if os.environ.get("XDG_DATA_HOME") else "the data directory"
    return _check_directory(data_home(), source, "set XDG_DATA_HOME to a directory you can write to (or unset it "
                                                 "to use ~/.local/share)")
