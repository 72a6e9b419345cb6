"""The spiral family's cache file: read back exactly, refused when it does not match, never run.

The family is computed on first use and kept under the user cache dir; reading the file must not
run code from it, and a file that does not match what this code would build must not be used.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from policies import spirals
from policies.spirals import SpiralFamily, cache_path, spiral_family

FIELDS = ("sigma", "theta", "rho", "theta_end", "theta_origin", "value", "label_grid")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CORNER_TRACKING_CACHE", str(tmp_path))
    return cache_path()


def arrays(family: SpiralFamily) -> dict[str, np.ndarray]:
    return {f: getattr(family, f).copy() for f in FIELDS}


def test_the_cache_lives_where_the_environment_says(cache, tmp_path):
    assert cache.parent == tmp_path and cache.suffix == ".npz"


def test_a_saved_family_loads_back_bit_for_bit(cache):
    family = spiral_family()
    spirals._save(family, cache)
    loaded = spirals._load(cache)
    assert loaded is not None
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(loaded, f), getattr(family, f))


def test_a_file_that_does_not_match_is_refused(cache):
    good = arrays(spiral_family())
    # A spiral changed in the 1e-9th place, digest made consistent: the re-integration refuses it.
    bad = {f: a.copy() for f, a in good.items()}
    bad["rho"][spirals.N_LABELS // 2, 5] += 1e-9
    np.savez(cache, digest=np.array(spirals._digest(bad)), **bad)
    assert spirals._load(cache) is None
    # A value changed, digest left alone: the digest refuses it.
    bad = {f: a.copy() for f, a in good.items()}
    bad["value"][10, 10] += 1e-3
    np.savez(cache, digest=np.array(spirals._digest(good)), **bad)
    assert spirals._load(cache) is None
    # The wrong shape (an older resolution).
    bad = {f: a[..., ::2].copy() for f, a in good.items()}
    np.savez(cache, digest=np.array(spirals._digest(bad)), **bad)
    assert spirals._load(cache) is None
    # Not an npz at all.
    cache.write_bytes(b"not an archive")
    assert spirals._load(cache) is None


class _Marker:
    """Unpickling this writes a file: the proof that reading ran code."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_reading_the_cache_runs_no_code_from_it(cache, tmp_path):
    marker = tmp_path / "ran"
    good = arrays(spiral_family())
    trap = np.empty(1, dtype=object)
    trap[0] = _Marker(str(marker))
    np.savez(cache, digest=np.array(spirals._digest(good)), **{**good, "rho": trap})
    assert spirals._load(cache) is None
    assert not marker.exists()
    with open(cache, "wb") as f:  # a bare pickle under the cache's name
        pickle.dump(_Marker(str(marker)), f)
    assert spirals._load(cache) is None
    assert not marker.exists()
