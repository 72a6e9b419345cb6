"""The spiral family's cache file: read back exactly, rebuilt when it does not check out, never run.

The family is computed on first use and kept under the user cache dir. Reading the file must not
run code from it; a file that is not the family this code builds (empty, truncated, foreign, an
edited table) is reported in one warning line and replaced by a fresh build, so that the planner
neither crashes nor uses it.
"""

from __future__ import annotations

import logging
import math
import pickle
import zipfile

import numpy as np
import pytest

from policies import game_values, spirals
from policies.spirals import SpiralFamily, build_spiral_family, cache_path, spiral_family

FIELDS = ("sigma", "theta", "rho", "theta_end", "theta_origin", "value", "label_grid")
# Starts whose values depend on the table (every word occurs among them).
PURSUERS = np.array([[3.0, -1.0], [-3.667396, 0.902057], [-5.299452, 1.629361], [2.0, -3.0]])
EVADERS = np.array([[-2.0, 2.0], [0.717424, -0.152093], [2.806016, -0.834492], [2.0, -1.0]])


@pytest.fixture(scope="module")
def fresh() -> SpiralFamily:
    """The family as this code builds it, independently of any cache."""
    return build_spiral_family()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cache path of its own, and no family loaded yet in this process (restored afterwards)."""
    monkeypatch.setenv("CORNER_TRACKING_CACHE", str(tmp_path))
    spiral_family.cache_clear()
    yield cache_path()
    spiral_family.cache_clear()


def members(family: SpiralFamily) -> dict[str, np.ndarray]:
    """The arrays of a well-formed cache file of this version."""
    out = {f: getattr(family, f).copy() for f in FIELDS}
    out["parameters"] = spirals._build_parameters()
    return out


def assert_same_family(a: SpiralFamily, b: SpiralFamily) -> None:
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def assert_rebuilt(cache, fresh, caplog) -> None:
    """spiral_family() gives the fresh family with one warning, and leaves a good file behind."""
    with caplog.at_level(logging.WARNING, logger="policies.spirals"):
        family = spiral_family()
    assert_same_family(family, fresh)
    warnings = [r for r in caplog.records if r.name == "policies.spirals"]
    assert len(warnings) == 1 and warnings[0].levelno == logging.WARNING
    line = warnings[0].getMessage()
    assert "\n" not in line and str(cache) in line and line.endswith("rebuilt")
    loaded, problem = spirals._load(cache)
    assert problem is None and loaded is not None
    assert_same_family(loaded, fresh)


def test_the_cache_lives_where_the_environment_says(cache, tmp_path):
    assert cache.parent == tmp_path and cache.suffix == ".npz"


def test_a_saved_family_loads_back_bit_for_bit(cache, fresh, caplog):
    spirals._save(fresh, cache)
    loaded, problem = spirals._load(cache)
    assert problem is None and loaded is not None
    assert_same_family(loaded, fresh)
    with caplog.at_level(logging.WARNING, logger="policies.spirals"):
        assert_same_family(spiral_family(), fresh)
    assert not caplog.records  # a good file is used without a word


def test_a_missing_cache_is_built_and_written_without_a_warning(cache, fresh, caplog):
    assert not cache.exists()
    with caplog.at_level(logging.WARNING, logger="policies.spirals"):
        assert_same_family(spiral_family(), fresh)
    assert not caplog.records
    assert spirals._load(cache)[1] is None


def good_bytes(cache, fresh) -> bytes:
    spirals._save(fresh, cache)
    return cache.read_bytes()


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda data: b"", id="empty"),
        pytest.param(lambda data: data[: len(data) // 2], id="truncated"),
        pytest.param(lambda data: data[:-100], id="cut-in-the-directory"),
        pytest.param(lambda data: b"PK\x03\x04" + b"\x00" * 64, id="a-broken-zip"),
        pytest.param(lambda data: b"not an archive at all", id="not-a-zip"),
    ],
)
def test_a_damaged_file_is_rebuilt(cache, fresh, caplog, damage):
    cache.write_bytes(damage(good_bytes(cache, fresh)))
    assert_rebuilt(cache, fresh, caplog)


def test_an_edited_value_table_is_rebuilt_and_the_planner_keeps_its_values(cache, fresh, caplog):
    """The value table replaced by a plausible one (3 % lower) in an otherwise well-formed file:
    the values the planner reads from the table must not change."""
    expected = game_values(PURSUERS, EVADERS, evader_speed=0.45).tracking_time
    spiral_family.cache_clear()
    bad = members(fresh)
    bad["value"] = bad["value"] * 0.97
    np.savez(cache, **bad)
    assert_rebuilt(cache, fresh, caplog)
    np.testing.assert_array_equal(
        game_values(PURSUERS, EVADERS, evader_speed=0.45).tracking_time, expected
    )


@pytest.mark.parametrize(
    ("field", "edit"),
    [
        ("rho", lambda a: a[spirals.N_LABELS // 2, 5:].__iadd__(1e-9)),
        ("theta_end", lambda a: a[spirals.N_LABELS // 2 :].__imul__(0.999)),
        ("theta_origin", lambda a: a.fill(np.inf)),
        ("label_grid", lambda a: a[0].__iadd__(1e-6)),
        ("sigma", lambda a: a.__imul__(1.0 + 1e-9)),
        ("parameters", lambda a: a.__setitem__(3, 8)),
    ],
)
def test_a_file_that_is_not_this_codes_family_is_rebuilt(cache, fresh, caplog, field, edit):
    bad = members(fresh)
    edit(bad[field])
    np.savez(cache, **bad)
    assert spirals._load(cache)[0] is None
    assert_rebuilt(cache, fresh, caplog)


def test_other_dtypes_shapes_and_members_are_refused(cache, fresh):
    for change in (
        {"value": members(fresh)["value"].astype(np.float32)},
        {"rho": members(fresh)["rho"][:, ::2].copy()},
        {"theta": members(fresh)["theta"].astype(complex)},
        {"extra": np.zeros(1)},
    ):
        np.savez(cache, **{**members(fresh), **change})
        family, problem = spirals._load(cache)
        assert family is None and problem
    bad = members(fresh)
    del bad["parameters"]
    np.savez(cache, **bad)
    assert spirals._load(cache)[0] is None


def test_a_member_that_inflates_past_a_table_is_refused_unread(cache, fresh):
    """A compressed member declaring more bytes than a table of its shape is refused from the
    zip directory, before anything is inflated."""
    good = members(fresh)
    # theta as a long run of zeros: a few KB compressed, 64 MB inflated.
    with zipfile.ZipFile(cache, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, array in good.items():
            big = np.zeros(8 * 2**20) if name == "theta" else array
            with archive.open(f"{name}.npy", "w") as out:
                np.lib.format.write_array(out, big)
    with zipfile.ZipFile(cache) as archive:
        theta = archive.getinfo("theta.npy")
    assert theta.compress_size < 2**20 < 2**26 <= theta.file_size
    family, problem = spirals._load(cache)
    assert family is None and "oversized" in problem


def test_a_folder_under_the_caches_name_is_reported_not_read(cache, fresh):
    cache.mkdir()
    family, problem = spirals._load(cache)
    assert family is None and problem == "is not a regular file"
    assert math.isfinite(float(spiral_family().value[0, 0]))  # built anyway


class _Marker:
    """Unpickling this writes a file: the proof that reading ran code."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_reading_the_cache_runs_no_code_from_it(cache, fresh, tmp_path):
    marker = tmp_path / "ran"
    trap = np.empty(1, dtype=object)
    trap[0] = _Marker(str(marker))
    np.savez(cache, **{**members(fresh), "rho": trap})
    assert spirals._load(cache)[0] is None
    assert not marker.exists()
    with open(cache, "wb") as f:  # a bare pickle under the cache's name
        pickle.dump(_Marker(str(marker)), f)
    assert spirals._load(cache)[0] is None
    assert not marker.exists()
