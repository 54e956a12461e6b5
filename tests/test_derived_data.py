"""Derived data on disk is verified before use and healed with one line, never trusted:
compiled kernel libraries (a size and hash record written with each), linear-solver
choices, the import registry, path fits and certified references; a cache location that
cannot be used is refused up front in one line naming it and the fix."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mskbench.bench.cli import main
from mskbench.bench.methods import linear_solver
from mskbench.formulations.kernels import compiler
from mskbench.formulations.mjcf_import import registry as import_registry
from mskbench.formulations.catalog import build_form, get_problem
from mskbench.formulations.kernels.library import form_kernels
from mskbench.formulations.support.notices import drain
from mskbench.reference.cache import ReferenceCache

ROOT = Path(__file__).resolve().parents[1]

TINY_C = {"tiny.c": "double msk_tiny(double x) { return 2.0 * x + 1.0; }\n"}
OTHER_C = {"other.c": "double msk_other(double x) { return x * x; }\n"}


def _tiny(directory, sources=TINY_C):
    return compiler.build_library("tiny", sources, directory=directory)


def _call(built):
    import ctypes

    fn = compiler.open_library(built.path).msk_tiny
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
    return fn(3.0)


def _truncate_half(p: Path):
    os.truncate(p, p.stat().st_size // 2)


def _garbage_same_size(p: Path):
    p.write_bytes(os.urandom(p.stat().st_size))


def _foreign_library(p: Path):
    shutil.copy(_tiny(p.parent / "foreign", OTHER_C).path, p)


def _no_record(p: Path):
    compiler._record_path(p).unlink()


def _record_garbage(p: Path):
    compiler._record_path(p).write_text("[1, 2]")


DAMAGE = {"truncated": (_truncate_half, "truncated"), "garbage": (_garbage_same_size, "not what was written"),
          "empty": (lambda p: p.write_bytes(b""), "0 bytes"), "foreign": (_foreign_library, ""),
          "no_record": (_no_record, "no size and hash record"),
          "record_garbage": (_record_garbage, "not a size and hash")}


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_a_damaged_kernel_library_is_rebuilt_with_one_line(kind, tmp_path, capsys):
    damage, said = DAMAGE[kind]
    first = _tiny(tmp_path)  # not loaded here before the damage: dlopen would hand back that mapping
    assert not first.from_cache
    damage(first.path)
    drain()
    again = _tiny(tmp_path)
    notes = drain()
    assert not again.from_cache and again.path == first.path and said in again.note
    assert len(notes) == 1 and str(first.path) in notes[0] and "rebuilding" in notes[0] and said in notes[0]
    assert _call(again) == 7.0
    assert _tiny(tmp_path).from_cache  # healed: the record matches again
    assert not drain()


def test_an_unloadable_library_is_removed_and_said_so(tmp_path):
    bad = tmp_path / "bad.so"
    bad.write_bytes(b"\x7fELF not really")
    with pytest.raises(compiler.CompilerUnavailable, match="cannot be loaded.*removed"):
        compiler.open_library(bad)
    assert not bad.exists()


def test_simulate_on_a_truncated_kernel_library_rebuilds_it(tmp_path):
    """The audit's SIGBUS: a library truncated to half was mapped and called."""
    env = dict(os.environ, MSKBENCH_CACHE=str(tmp_path / "cache"))
    args = [sys.executable, "-m", "mskbench.bench.cli", "simulate", "--problem", "kick", "--method", "rk4",
            "--step", "0.01", "--out", str(tmp_path / "out")]
    first = subprocess.run(args, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    (lib,) = (tmp_path / "cache" / "kernels").glob("kick_explicit-kernels-*.so")
    _truncate_half(lib)
    second = subprocess.run(args, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    healed = [line for line in (second.stdout + second.stderr).splitlines() if str(lib) in line]
    assert len(healed) == 1 and "truncated" in healed[0] and "rebuilding" in healed[0], healed
    assert first.stdout.splitlines()[-1].split("error")[1].split(",")[0] == \
        second.stdout.splitlines()[-1].split("error")[1].split(",")[0]


BAD_CHOICES = {"list": [], "null": None, "no_timings": {"choice": "dense"},
               "bad_choice": {"choice": "lu", "dense_s": 1e-6, "sparse_s": 1e-6, "schur_s": None},
               "nan_timing": {"choice": "dense", "dense_s": float("nan"), "sparse_s": 1e-6, "schur_s": None},
               "not_json": "{oops"}


@pytest.fixture(scope="module")
def implicit_kick(tmp_path_factory):
    form = build_form(get_problem("kick"), "implicit")
    form_kernels(form, directory=tmp_path_factory.mktemp("kernels"))
    return form, get_problem("kick").scenario("kick_ramp")


@pytest.mark.parametrize("kind", sorted(BAD_CHOICES))
def test_a_bad_linear_solver_choice_is_measured_again(kind, implicit_kick, monkeypatch):
    form, scenario = implicit_kick
    path = f"{form_kernels(form).library.path}.linsol.json"
    bad = BAD_CHOICES[kind]
    Path(path).write_text(bad if isinstance(bad, str) else json.dumps(bad))
    monkeypatch.setattr(linear_solver, "_CHOICES", {})
    drain()
    got = linear_solver.measured_linear_solver(form, scenario)
    notes = drain()
    assert len(notes) == 1 and path in notes[0] and "measured again" in notes[0], notes
    assert got["choice"] in linear_solver.MEASURED_SOLVERS and got["stored"] == path
    assert linear_solver._bad_choice(path, form) is None  # the file was rewritten whole


@pytest.mark.parametrize("where,expected", [("file", "is not a directory"), ("devnull", "is not a directory"),
                                            ("under_a_file", "cannot be created"),
                                            ("proc", "cannot be created")])
@pytest.mark.parametrize("command", [["simulate", "--problem", "kick", "--method", "rk4", "--step", "0.01"],
                                     ["run", "--problem", "kick", "--method", "rk4", "--workers", "0"]])
def test_an_unusable_cache_location_is_refused_up_front(where, expected, command, tmp_path, monkeypatch, capsys):
    (tmp_path / "a_file").write_text("x")
    cache = {"file": tmp_path / "a_file", "devnull": Path(os.devnull), "under_a_file": tmp_path / "a_file" / "c",
             "proc": Path("/proc/mskbench-cache")}[where]
    monkeypatch.setenv("MSKBENCH_CACHE", str(cache))
    out = tmp_path / "out"
    assert main(command + ["--out", str(out)]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "MSKBENCH_CACHE" in lines[0] and str(cache) in lines[0] and expected in lines[0]
    assert not out.exists() and (tmp_path / "a_file").read_text() == "x"


def test_a_read_only_cache_location_is_refused(tmpfs, tmp_path, monkeypatch, capsys):
    tmpfs.read_only()
    for cache in (tmpfs.path, tmpfs.path / "mskbench"):
        monkeypatch.setenv("MSKBENCH_CACHE", str(cache))
        assert main(["simulate", "--problem", "kick", "--method", "rk4", "--step", "0.01",
                     "--out", str(tmp_path / "o")]) == 2
        lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert len(lines) == 1 and str(cache) in lines[0], lines
        assert "not writable" in lines[0] or "Read-only file system" in lines[0]
    assert not (tmp_path / "o").exists()


BAD_REGISTRIES = {
    "entry_a_string": ({"models": {"foo": "bar"}}, "entry 'foo' is str"),
    "models_a_list": ({"models": ["foo"]}, "is not a registry"),
    "a_list": ([1, 2], "is not a registry"),
    "no_source": ({"models": {"foo": {"options": {}}}}, "has no source file"),
    "options_a_string": ({"models": {"foo": {"source": "/x.xml", "options": "fast"}}}, "no import options"),
    "bad_name": ({"models": {"my model": {"source": "/x.xml", "options": {}}}}, "not a problem name"),
    "not_json": ("{\"models\": ", "is damaged"),
}


@pytest.mark.parametrize("kind", sorted(BAD_REGISTRIES))
@pytest.mark.parametrize("command", [["list"], ["simulate", "--problem", "foo", "--method", "rk4", "--step", "0.01"]])
def test_a_bad_import_registry_is_named_with_the_fix(kind, command, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    doc, expected = BAD_REGISTRIES[kind]
    reg = import_registry.registry_path()
    reg.parent.mkdir(parents=True)
    reg.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    extra = ["--out", str(tmp_path / "out")] if command[0] != "list" else []
    assert main(command + extra) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and str(reg) in lines[0] and expected in lines[0] and "delete" in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_a_registry_in_the_old_place_moves_to_the_data_directory(tmp_path, monkeypatch, capsys):
    """The import registry used to live under the cache root, where clearing caches lost it:
    the first command that reads it moves it to the data directory, saying so once."""
    from test_mjcf_import import _arm

    cache, data = tmp_path / "cache", tmp_path / "data"
    monkeypatch.setenv("MSKBENCH_CACHE", str(cache))
    monkeypatch.setenv("XDG_DATA_HOME", str(data))
    (tmp_path / "foo.xml").write_text(_arm())
    old = import_registry.legacy_registry_path()
    old.parent.mkdir(parents=True)
    record = {"source": str(tmp_path / "foo.xml"), "options": {}, "summary": {}}
    old.write_text(json.dumps({"format": 1, "models": {"foo": record}}))
    assert import_registry.registry_path() == data / "mskbench" / "registry.json"
    assert main(["list"]) == 0
    out = capsys.readouterr()
    assert "foo" in out.out
    moved = [line for line in out.err.splitlines() if "moved" in line]
    assert len(moved) == 1 and str(old) in moved[0] and str(import_registry.registry_path()) in moved[0]
    assert not old.exists() and json.loads(import_registry.registry_path().read_text())["models"]["foo"] == record
    shutil.rmtree(cache)  # clearing the caches keeps the record
    assert main(["list"]) == 0 and "foo" in capsys.readouterr().out


def test_options_a_registry_entry_cannot_take_are_named(tmp_path, monkeypatch, capsys):
    from test_mjcf_import import _arm

    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    (tmp_path / "foo.xml").write_text(_arm())
    import_registry.write_registry({"foo": {"source": str(tmp_path / "foo.xml"), "options": {"speed": 3}}})
    assert main(["simulate", "--problem", "foo", "--method", "rk4", "--step", "0.01",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "foo" in err and "speed" in err and "Traceback" not in err


# -- references ---------------------------------------------------------------------------
def _kick_run(out):
    return main(["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)])


def _rows(out):
    from mskbench.bench.results.store import ResultsStore

    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        runs = list(st.runs()["run_id"])
        return [st.results(r).sort_values(["case_id", "metric"]).reset_index(drop=True)
                [["case_id", "metric", "value", "unit", "status"]] for r in runs]


def _nan_states(path: Path):
    with np.load(path) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    arrays["x"] = np.full_like(arrays["x"], np.nan)
    np.savez_compressed(path, **arrays)


@pytest.fixture(scope="module")
def kick_out(tmp_path_factory):
    """A results directory holding one run of kick with rk4 and its reference."""
    out = tmp_path_factory.mktemp("kick") / "out"
    assert _kick_run(out) == 0
    return out


@pytest.mark.parametrize("damage,said", [(_nan_states, "not all finite"), (_truncate_half, "BadZipFile")])
def test_a_damaged_reference_is_computed_again(damage, said, kick_out, tmp_path, capsys):
    """The audit's all-NaN reference was accepted and every case called "ok"."""
    out = tmp_path / "out"
    shutil.copytree(kick_out, out)
    (ref,) = (out / "references").glob("*.npz")
    damage(ref)
    capsys.readouterr()
    assert _kick_run(out) == 0
    text = capsys.readouterr()
    healed = [line for line in (text.out + text.err).splitlines() if str(ref) in line]
    assert healed and all(line == healed[0] for line in healed) and said in healed[0], healed
    first, second = _rows(out)
    assert first.drop(columns="value").equals(second.drop(columns="value"))
    errors = first["unit"] == "deg"  # the errors against the reference (times differ run to run)
    assert errors.sum() >= 6
    np.testing.assert_allclose(first["value"][errors], second["value"][errors], rtol=1e-9)
    assert ReferenceCache(out / "references").load(_key_of(ref)) is not None  # stored whole again


def _key_of(path: Path) -> str:
    with np.load(path) as data:
        return json.loads(str(data["metadata"]))["key"]


def test_reference_arrays_of_the_wrong_shape_are_refused(kick_out, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(kick_out, out)
    (ref,) = (out / "references").glob("*.npz")
    key = _key_of(ref)
    with np.load(ref) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    for k, v in (("x", arrays["x"][:-3]), ("t", arrays["t"][::-1]), ("xdot", arrays["xdot"].ravel())):
        np.savez_compressed(ref, **dict(arrays, **{k: v}))
        drain()
        assert ReferenceCache(out / "references").load(key) is None
        assert len(drain()) == 1
    np.savez_compressed(ref, **arrays)
    assert ReferenceCache(out / "references").load(key) is not None and not drain()


@pytest.mark.parametrize("content", ["[]", "null", '{"key": "x", "fits": []}', "{oops", "CORRECT_KEY_NO_FITS",
                                     "CORRECT_KEY_NAN"])
def test_a_bad_path_fit_cache_is_fitted_again(content, tmp_path, monkeypatch):
    from mskbench.formulations.mjcf_import.importer import import_mjcf
    from test_mjcf_import import _arm

    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    model = tmp_path / "arm.xml"
    model.write_text(_arm())
    first = import_mjcf(str(model))
    (fits,) = (tmp_path / "cache" / "imports").glob("*.json")
    good = json.loads(fits.read_text())
    if content == "CORRECT_KEY_NO_FITS":
        content = json.dumps({"key": good["key"], "fits": []})
    elif content == "CORRECT_KEY_NAN":
        bad = json.loads(fits.read_text())
        bad["fits"][0]["coefficients"] = [float("nan")] * len(bad["fits"][0]["coefficients"])
        content = json.dumps(bad)
    fits.write_text(content)
    drain()
    again = import_mjcf(str(model))
    notes = drain()
    assert len(notes) == 1 and str(fits) in notes[0] and "fitting again" in notes[0], notes
    assert json.loads(fits.read_text()) == good
    q = np.array([0.3])
    np.testing.assert_allclose(np.asarray(again._length_function(q)), np.asarray(first._length_function(q)))
