"""The disk cache of the derived model (issue 16): cached and derived functions agree, keys rebuild."""
import numpy as np
import pytest

from r3lib import codecache
from r3lib.model import body_data as rb
from r3lib.model import derivation
from r3lib.model import robot as model

RNG = np.random.default_rng(16)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("R3LIB_CACHE", str(tmp_path))
    return tmp_path


def load_or_derive(key: str) -> dict:
    """The model functions under ``key``: from the cache, or derived and saved."""
    return {f.name(): f for f in codecache.cached_functions(model.MODEL_CACHE_NAME, key, model._derived_list)}


def _derived() -> dict:
    return {f.name(): f for f in model._derived_list()}


def _fail():
    raise AssertionError("the model was derived although the cache holds it")


def test_cached_model_agrees_with_the_derivation(cache, monkeypatch):
    """Saved, loaded back without deriving, and equal to the sympy derivation to 1e-14
    on random states, with loads spread over 0 to 15 kg."""
    derived = _derived()
    load_or_derive("k1")
    assert codecache.function_file(model.MODEL_CACHE_NAME, "k1").exists()
    monkeypatch.setattr(model, "_derived_list", _fail)
    cached = load_or_derive("k1")
    assert sorted(cached) == sorted(derived) == sorted(model.MODEL_FUNCTION_NAMES + ("V",))
    loads = np.r_[0.0, 15.0, RNG.uniform(0, 15, 48)]
    for load in loads:
        q, qd, u = RNG.uniform(-3, 3, 3), RNG.uniform(-5, 5, 3), RNG.uniform(-7.5, 7.5, 3)
        args = {"M": (q, load), "chi_d": (q, qd, load), "chi_g": (q, load), "qdd": (q, qd, u, load),
                "tip": (q,), "joint3": (q,), "V": (q, load)}
        for name, a in args.items():
            ref = np.array(derived[name](*a))
            assert np.all(np.abs(np.array(cached[name](*a)) - ref) <= 1e-14 * np.maximum(1.0, np.abs(ref))), name


def test_the_solvers_use_the_cached_functions():
    f = model.casadi_functions()
    assert [getattr(f, k).name() for k in ("mass_matrix", "coriolis", "gravity", "qdd", "tip", "joint3")] == list(
        model.MODEL_FUNCTION_NAMES)
    assert f.qdd.n_instructions() == derivation.derive_casadi_functions().qdd.n_instructions()


def test_the_key_follows_body_data_and_version(monkeypatch):
    key = model.model_key()
    assert model.model_key() == key
    monkeypatch.setattr(rb, "GRAVITY", 9.80665)
    assert model.model_key() != key
    monkeypatch.undo()
    monkeypatch.setattr(model, "__version__", "99.0")
    assert model.model_key() != key


def test_a_changed_key_rebuilds(cache, monkeypatch):
    calls = []
    derive = model._derived_list
    monkeypatch.setattr(model, "_derived_list", lambda: calls.append(1) or derive())
    load_or_derive("k1")
    load_or_derive("k1")
    assert len(calls) == 1
    load_or_derive("k2")
    assert len(calls) == 2
    assert sorted(p.name for p in cache.iterdir()) == ["r3_model_k1.casadi", "r3_model_k2.casadi"]  # no temp files


def test_a_damaged_cache_file_is_rebuilt(cache):
    path = codecache.function_file("f", "k")
    path.write_text("not a serialized function")
    assert codecache.load_functions("f", "k") is None
    funs = codecache.cached_functions("f", "k", lambda: [derivation.derive_casadi_functions().tip])
    assert np.allclose(np.array(funs[0]([0, 0, 0])).ravel(), [0, 0, 1.48])
    assert codecache.load_functions("f", "k")[0].name() == "tip"
