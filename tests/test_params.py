"""The 17-parameter vector: names, bounds, encode/decode."""

import math

import numpy as np
import pytest

import nao_walk_env
from nao_walk_env.params import PARAM_UNITS, as_dict


def test_names_in_the_papers_order():
    assert nao_walk_env.PARAM_NAMES == (
        "omega", "K12", "K23", "H", "h", "gamma",
        "p_gain1", "d_gain1", "p_gain2", "d_gain2", "p_gain3", "d_gain3", "p_gain4", "d_gain4",
        "roll", "stride", "alpha_max",
    )  # fmt: skip
    assert len(PARAM_UNITS) == 17


def test_bounds_are_physically_sensible():
    lo = dict(zip(nao_walk_env.PARAM_NAMES, nao_walk_env.PARAM_LOW, strict=True))
    hi = dict(zip(nao_walk_env.PARAM_NAMES, nao_walk_env.PARAM_HIGH, strict=True))
    assert np.all(nao_walk_env.PARAM_LOW < nao_walk_env.PARAM_HIGH)
    # stepping frequency the joints can track
    assert hi["omega"] / (2 * math.pi) <= 2.5
    # synchronising coupling sign included
    assert lo["K12"] < 0 and lo["K23"] < 0
    # hip heights the legs reach: below the straight leg (0.27 m hip-to-sole)
    assert hi["H"] < 0.27 and lo["H"] > 0.05 + 0.02
    assert 0 < lo["h"] and hi["h"] < lo["H"]


def test_encode_decode_roundtrip():
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, 17).astype(np.float32)
    assert np.allclose(nao_walk_env.encode(nao_walk_env.decode(a)), a, atol=1e-6)
    assert np.allclose(nao_walk_env.decode(-np.ones(17)), nao_walk_env.PARAM_LOW)
    assert np.allclose(nao_walk_env.decode(np.ones(17)), nao_walk_env.PARAM_HIGH)


def test_dict_roundtrip_and_errors():
    x = nao_walk_env.decode(np.zeros(17))
    assert np.array_equal(nao_walk_env.from_dict(as_dict(x)), x)
    with pytest.raises(ValueError, match="missing"):
        nao_walk_env.from_dict({"omega": 1.0})
    with pytest.raises(ValueError, match="shape"):
        nao_walk_env.decode(np.zeros(3))


def test_default_action_is_inside_the_box():
    a = nao_walk_env.DEFAULT_ACTION
    assert a.dtype == np.float32 and a.shape == (17,)
    assert np.all(np.abs(a) <= 1.0)
