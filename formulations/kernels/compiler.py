"""Build C sources into shared libraries once, and keep them in an on-disk cache.

Used for a form's CasADi-generated kernels (:mod:`formulations.kernels.library`), the compiled
step loops (:mod:`bench.methods.compiled`) and the MuJoCo callbacks. A library is stored
as ``CACHE/<label>-<key16>.so``; the key is a SHA-256 of

- the C sources themselves (a form's generated code holds every equation and parameter
  of the model, so a changed model never reuses a stale library),
- the compiler's identity (``cc --version`` and ``cc -dumpmachine``) and the flags (with
  ``-march=native``, the CPU's model and instruction-set flags too: :func:`cpu_identity`),
- the package versions the code was generated with (casadi; mujoco for code that
  includes its headers) and :data:`CACHE_FORMAT`.

A second build with the same key compiles nothing. Compilation takes a file lock, so two
worker processes asking for the same library build it once; the library is written under
a temporary name and renamed, so a killed build never leaves a half-written file.

A cached library is verified before it is used: its size and SHA-256 are recorded beside
it (``<library>.sha256``) when it is built, and a library whose record is missing or does
not match (truncated, overwritten, another program's file) is rebuilt, with one line
saying so (:func:`formulations.support.notices.notice`); loading it is never tried.

The libraries are kept in the ``kernels`` cache (:func:`formulations.support.cache.cache_directory`).
"""

from __future__ import annotations

import ctypes
import fcntl
import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from ..support.cache import CacheUnavailable, cache_directory, check_cache_root
from ..support.notices import notice

#: Bumped when the layout or meaning of cached libraries changes (2: a size and hash
#: record beside every library).
CACHE_FORMAT = 2
#: Flags for every library. ``-ffp-contract=off`` keeps the compiled arithmetic the same
#: as the interpreted one (no fused multiply-add), so backends agree to rounding.
DEFAULT_FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
#: For generated code above LARGE_CODE_BYTES: -O1, because gcc's -O2 time grows much faster
#: than linearly with the size of one straight-line function.
LARGE_CODE_FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
LARGE_CODE_BYTES = 1_500_000
#: Between LARGE_CODE_BYTES and NATIVE_CODE_BYTES (the structured Jacobians of full-size
#: models): -O3 for this CPU, faster than -O1 and -O2 with every result bit for bit the same
#: (no fused multiply-add, no fast-math); the CPU is in the cache key. The bound is the whole
#: library's C; larger code (CasADi's AD Jacobians of a full model) stays at -O1. Measured in
#: docs/results/2026-12-21-step-cost-structured-jacobians.md.
NATIVE_CODE_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared")
NATIVE_CODE_BYTES = 16_000_000


def flags_for(code_bytes: int, vector: bool = False) -> tuple:
    """Compiler flags for generated code of this size (see LARGE_CODE_FLAGS, NATIVE_CODE_FLAGS).

    ``vector``: the code has loops written for vector registers (the path tables of
    :mod:`formulations.kernels.path_tables`): ``-march=native`` whatever the size, because
    without it gcc emulates their four-double vectors in SSE2 halves, three times slower
    (docs/results/2026-12-22-step-cost-tables.md)."""
    if code_bytes <= LARGE_CODE_BYTES:
        flags = DEFAULT_FLAGS
    else:
        flags = NATIVE_CODE_FLAGS if code_bytes <= NATIVE_CODE_BYTES else LARGE_CODE_FLAGS
    if vector and "-march=native" not in flags:
        flags = (flags[0], "-march=native", *flags[1:])
    return flags


class CompilerUnavailable(RuntimeError):
    """No working C compiler: the compiled backend cannot be used."""


def _digest(path: Path) -> dict:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return {"size": path.stat().st_size, "sha256": h.hexdigest()}


def _record_path(target: Path) -> Path:
    return target.with_name(target.name + ".sha256")


def _damage(target: Path) -> str | None:
    """Why the cached library ``target`` cannot be trusted (None: it matches its record)."""
    try:
        record = json.loads(_record_path(target).read_text())
    except FileNotFoundError:
        return "no size and hash record beside it"
    except (OSError, ValueError) as exc:
        return f"its record is unreadable ({exc})"
    if not isinstance(record, dict) or not isinstance(record.get("size"), int):
        return "its record is not a size and hash"
    try:
        found = _digest(target)
    except OSError as exc:
        return f"it cannot be read ({exc.strerror or exc})"
    if found["size"] != record["size"]:
        return f"{found['size']} bytes where {record['size']} were written (truncated or overwritten)"
    if found["sha256"] != record.get("sha256"):
        return "its content is not what was written"
    return None


def compiler_command() -> str | None:
    """The C compiler to use: ``$CC`` if set, else ``cc``; None if neither is on the PATH."""
    cc = os.environ.get("CC", "cc")
    return shutil.which(cc)


@functools.lru_cache(maxsize=None)
def compiler_identity(cc: str) -> str:
    """``cc --version`` (first line) and ``cc -dumpmachine``: part of every cache key."""
    try:
        ver = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        mach = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CompilerUnavailable(f"C compiler {cc!r} does not run: {exc}") from None
    if ver.returncode != 0:
        raise CompilerUnavailable(f"C compiler {cc!r} does not run: {ver.stderr.strip()[:200]}")
    return f"{ver.stdout.splitlines()[0] if ver.stdout else cc} | {mach.stdout.strip()}"


@functools.lru_cache(maxsize=None)
def cpu_identity() -> str:
    """The CPU's model name and instruction-set flags (``/proc/cpuinfo``): part of the key
    of code built with ``-march=native``, which may not run on another CPU."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        import platform

        return f"cpu {platform.processor() or platform.machine()}"
    fields = {}
    for line in text.splitlines():
        if not line.strip():
            break  # the first processor is enough
        k, _, v = line.partition(":")
        fields[k.strip()] = v.strip()
    flags = hashlib.sha256(fields.get("flags", "").encode()).hexdigest()[:16]
    return f"cpu {fields.get('model name', '?')} flags {flags}"


def compiler_available() -> bool:
    """True if a C compiler runs here (the compiled backend is then the default)."""
    cc = compiler_command()
    if cc is None:
        return False
    try:
        compiler_identity(cc)
    except CompilerUnavailable:
        return False
    return True


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


@dataclass(frozen=True)
class BuiltLibrary:
    """A compiled shared library and how it was obtained.

    Attributes
    ----------
    path : Path
    key : str
        The cache key (SHA-256 hex).
    compile_s : float
        Wall time spent generating nothing and compiling here, s (0 when from the cache).
    from_cache : bool
    note : str
        Why the library was rebuilt when the cached one was damaged ("" otherwise).
    """

    path: Path
    key: str
    compile_s: float
    from_cache: bool
    note: str = ""


def build_library(label: str, sources: dict[str, str], *, include_dirs=(), libraries=(),
                  library_dirs=(), extra_key=(), flags=DEFAULT_FLAGS,
                  directory: str | os.PathLike | None = None) -> BuiltLibrary:
    """Compile ``sources`` (file name -> C text) into one shared library, or reuse it.

    Parameters
    ----------
    label : str
        Readable part of the file name (a model's name).
    sources : dict of str -> str
        The C translation units.
    include_dirs, libraries, library_dirs : sequences of str
        ``-I``, ``-l`` (given as full ``-l:name`` or plain names) and ``-L`` (with rpath).
    extra_key : sequence of str
        More items that must change the key (versions of code the sources depend on).
    flags : sequence of str
    directory : path, optional
        Cache directory (default :func:`cache_directory`).

    Raises
    ------
    CompilerUnavailable
        No C compiler, or it failed; the message carries the compiler's output.
    """
    cc = compiler_command()
    if cc is None:
        raise CompilerUnavailable("no C compiler found (set CC or install cc); use the 'vm' backend")
    h = hashlib.sha256()
    native = [cpu_identity()] if any("=native" in f for f in flags) else []
    for item in (f"format {CACHE_FORMAT}", compiler_identity(cc), " ".join(flags), *native,
                 f"casadi {_version('casadi')}", *extra_key, *[f"-I{d}" for d in include_dirs],
                 *[f"-l{x}" for x in libraries]):
        h.update(item.encode())
        h.update(b"\0")
    for name in sorted(sources):
        h.update(name.encode())
        h.update(b"\0")
        h.update(sources[name].encode())
        h.update(b"\0")
    key = h.hexdigest()
    if directory is None:
        check_cache_root()
        root = cache_directory()
    else:
        root = Path(directory)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CacheUnavailable(f"cache directory {str(root)!r} cannot be created ({exc.strerror or exc}); "
                               f"set MSKBENCH_CACHE to a directory you can write to") from None
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in label)[:60]
    target = root / f"{safe}-{key[:16]}.so"
    if target.exists() and _damage(target) is None:
        return BuiltLibrary(target, key, 0.0, True)
    lock = root / f".{safe}-{key[:16]}.lock"
    with open(lock, "w") as lf:
        fcntl.flock(lf, fcntl.LOCK_EX)
        try:
            note = ""
            if target.exists():  # built by another process while we waited, or damaged
                why = _damage(target)
                if why is None:
                    return BuiltLibrary(target, key, 0.0, True)
                note = f"rebuilt {target.name}: the cached library was damaged ({why})"
                notice(f"kernel cache: {target}: {why}; rebuilding it")
                for stale in (target, _record_path(target)):
                    stale.unlink(missing_ok=True)
            start = time.perf_counter()
            with tempfile.TemporaryDirectory(dir=root, prefix=f".build-{safe}-") as tmp:
                files = []
                for name, text in sources.items():
                    p = Path(tmp) / name
                    p.write_text(text)
                    files.append(str(p))
                out = Path(tmp) / "lib.so"
                cmd = [cc, *flags, *files, "-o", str(out), *[f"-I{d}" for d in include_dirs]]
                for d in library_dirs:
                    cmd += [f"-L{d}", f"-Wl,-rpath,{d}"]
                cmd += [f"-l{x}" for x in libraries] + ["-lm"]
                size_kb = sum(len(t) for t in sources.values()) / 1e3
                returncode, stderr = _compile(cmd, label, size_kb)
                if returncode != 0:
                    raise CompilerUnavailable(f"compiling {label} failed ({' '.join(cmd[:3])} ...): "
                                              f"{stderr.strip()[-1500:]}")
                record = Path(tmp) / "lib.so.sha256"
                record.write_text(json.dumps(_digest(out)))
                os.replace(record, _record_path(target))  # the record first: a library without one is rebuilt
                os.replace(out, target)
            return BuiltLibrary(target, key, time.perf_counter() - start, False, note)
        finally:
            fcntl.flock(lf, fcntl.LOCK_UN)


#: A compile running longer than this (s) says so, and again at each further interval:
#: large models' kernels take 20-30 s in ``cc``, which would otherwise print nothing.
PROGRESS_S = 10.0


def _compile(cmd, label: str, size_kb: float) -> tuple[int, str]:
    """Run the compiler; (return code, stderr). A line on stderr every :data:`PROGRESS_S`
    while it runs."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    start = time.perf_counter()
    while True:
        try:
            _, err = proc.communicate(timeout=PROGRESS_S)
            return proc.returncode, err
        except subprocess.TimeoutExpired:
            try:
                print(f"mskbench: compiling {label} ({size_kb:.0f} kB of C): "
                      f"{time.perf_counter() - start:.0f} s so far ...", file=sys.stderr, flush=True)
            except (OSError, ValueError):
                pass
        except BaseException:
            proc.kill()
            proc.wait()
            raise


def open_library(path: Path) -> ctypes.CDLL:
    """``ctypes.CDLL`` of a verified library; one that still cannot be loaded is removed
    (the next build makes it again) and :class:`CompilerUnavailable` says so."""
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        for stale in (path, _record_path(path)):
            stale.unlink(missing_ok=True)
        raise CompilerUnavailable(f"the compiled library {path} cannot be loaded ({exc}); it was removed "
                                  f"from the cache and is rebuilt on the next run") from None


def load_library(built: BuiltLibrary, signatures: dict) -> ctypes.CDLL:
    """Load a built library and declare its C functions: ``signatures`` maps a function
    name to (restype, argtypes)."""
    lib = open_library(built.path)
    for name, (restype, argtypes) in signatures.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    return lib


def mujoco_build_args(*include_dirs) -> dict:
    """``build_library`` arguments for C code that uses MuJoCo's API: the installed mujoco
    wheel's own headers and ``libmujoco`` (so the library shares MuJoCo's globals, its
    ``mjcb_*`` callbacks among them, with the Python bindings), and its version in the key."""
    import mujoco

    root = Path(mujoco.__file__).resolve().parent
    libs = sorted(root.glob("libmujoco.so*"))
    if not libs:
        raise CompilerUnavailable(f"no libmujoco.so in {root}: cannot link C code against MuJoCo")
    return dict(include_dirs=[str(root / "include"), *map(str, include_dirs)],
                libraries=[f":{libs[0].name}"], library_dirs=[str(root)],
                extra_key=[f"mujoco {mujoco.__version__}"])
