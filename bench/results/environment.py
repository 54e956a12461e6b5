"""What a run records about where it ran: machine, package and compiler versions, git
commit and a hash of any uncommitted diff."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from mskbench.formulations.kernels.compiler import CompilerUnavailable, compiler_command, compiler_identity

PACKAGES = ("mskbench", "casadi", "mujoco", "numpy", "scipy", "pandas", "matplotlib",
            "pytest-benchmark", "opensim")


#: The variable that names this machine for the comparisons (``--machine NAME`` sets it).
MACHINE_ENV = "MSKBENCH_MACHINE"


def machine_name() -> str | None:
    """The name given to this machine (``$MSKBENCH_MACHINE``), or None."""
    return os.environ.get(MACHINE_ENV, "").strip() or None


def machine_info() -> dict:
    """CPU model, core count, memory and OS of this machine, and the name given to it
    (``name``, None when none was: the comparisons then match machines by their hardware,
    :func:`bench.results.compare.same_machine`)."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = None
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_bytes": memory,
            "os": platform.platform(), "machine": platform.machine(),
            "hostname": platform.node(), "name": machine_name()}


def run_versions() -> dict:
    """What a run records as its ``versions``: :func:`package_versions`, the C compiler
    (``cc --version`` and target) and, for a checkout with local changes, a hash of the
    uncommitted diff (``git_diff``): the compare names them where they differ."""
    out = package_versions()
    cc = compiler_command()
    try:
        out["compiler"] = compiler_identity(cc) if cc else None
    except CompilerUnavailable:
        out["compiler"] = None
    out["git_diff"] = git_diff_hash()
    return out


def package_versions() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    out["ipopt"] = ipopt_version()
    return out


def ipopt_version() -> str | None:
    """The IPOPT version CasADi's plugin carries (from its banner on a trivial solve)."""
    try:
        import io
        import re
        import contextlib

        import casadi as ca

        x = ca.SX.sym("x")
        buf = io.StringIO()
        solver = ca.nlpsol("v", "ipopt", {"x": x, "f": x * x},
                           {"ipopt": {"print_level": 5, "max_iter": 0, "sb": "no"}, "print_time": False})
        # CasADi routes IPOPT's log through Python; its one-time banner goes to the C stdout,
        # which is muted here so that quiet runs stay quiet.
        saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            with contextlib.redirect_stdout(buf):
                solver(x0=1.0)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)
        m = re.search(r"Ipopt version ([0-9.]+)", buf.getvalue())
        return m.group(1) if m else None
    except Exception:  # pragma: no cover - a missing plugin is recorded as unknown
        return None


#: Where mskbench's own files are: a git checkout, or an installed copy.
CHECKOUT = Path(__file__).resolve().parents[2]


def git_diff_hash(root: Path = CHECKOUT) -> str | None:
    """Short SHA-256 of ``git diff HEAD`` of the checkout (tracked files), None when clean
    or outside a checkout."""
    root = Path(root)
    if not (root / ".git").exists():
        return None
    try:
        diff = subprocess.run(["git", "--no-optional-locks", "-C", str(root), "diff", "HEAD"],
                              capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    if diff.returncode != 0 or not diff.stdout.strip():
        return None
    return hashlib.sha256(diff.stdout).hexdigest()[:12]


def git_commit(root: Path = CHECKOUT) -> str | None:
    """The commit of the mskbench checkout ``root`` (suffix ``+dirty`` if it has local
    changes); None outside a checkout (an installed copy), where git is not run at all. git
    runs with ``--no-optional-locks``: reading the commit never takes the index lock."""
    root = Path(root)
    if not (root / ".git").exists():
        return None
    git = ["git", "--no-optional-locks", "-C", str(root)]
    try:
        sha = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if sha.returncode != 0:
            return None
        dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None
