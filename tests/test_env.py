"""The corner tracking env: PettingZoo's own checks, semantics, bad input, pickling, rendering."""

from __future__ import annotations

import copy
import doctest
import functools
import json
import math
import pickle
import types
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)

import corner_env
from corner_env import (
    GameConfig,
    corner_tracking,
    decode_observation,
    env,
    parallel_env,
    raw_env,
    render,
    rules,
    world,
)

# Constructor arguments that change the game's geometry or its end, for the official checkers.
SETTINGS = [
    {},
    {"corner_angle": 0.4},
    {"corner_angle": 2.7, "evader_speed": 1.3},
    {"terminate_in_star": False, "max_cycles": 150},
    {
        "dt": 0.2,
        "pursuer_speed": 2.0,
        "arena_half_width": 4.0,
        "pursuer_distance": (0.5, 3.5),
        "evader_distance": (0.5, 3.5),
    },
]
# Far apart and well in sight of each other, one step of S*'s boundary away: a few random steps
# cannot end the episode.
SAFE_START = {"pursuer": (4.0, -1.0), "evader": (-1.0, 4.0)}
STILL = {"pursuer": np.zeros(2, np.float32), "evader": np.zeros(2, np.float32)}


def play(game, actions_of, max_steps=10_000):
    """Step until the episode ends; return a list of (rewards, terminations, truncations, infos)."""
    history = []
    for _ in range(max_steps):
        if not game.agents:
            break
        _, rewards, terminations, truncations, infos = game.step(actions_of(game))
        history.append((rewards, terminations, truncations, infos))
    return history


# --- PettingZoo's and Gymnasium's checkers --------------------------------------------------


@pytest.mark.parametrize("kwargs", SETTINGS)
def test_parallel_api(kwargs):
    parallel_api_test(parallel_env(**kwargs), num_cycles=500)


@pytest.mark.parametrize("kwargs", SETTINGS)
def test_aec_api(kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # api_test reports most findings as warnings
        api_test(env(**kwargs), num_cycles=300)
    # The game's agents are "pursuer" and "evader", not the "player_0" style api_test suggests.
    findings = [str(w.message) for w in caught if "named in the format" not in str(w.message)]
    assert findings == []


@pytest.mark.parametrize("kwargs", SETTINGS[:3])
def test_seed_tests(kwargs):
    parallel_seed_test(functools.partial(parallel_env, **kwargs), num_cycles=300)
    seed_test(functools.partial(env, **kwargs), num_cycles=300)


@pytest.mark.parametrize("kwargs", [{}, {"corner_angle": 2.5}])
def test_render_test(kwargs):
    render_test(functools.partial(env, **kwargs))


class _SafeStartEnv(raw_env):
    """The real env, every reset from SAFE_START, so random play only ends at the horizon."""

    def reset(self, seed=None, options=None):
        return super().reset(seed=seed, options=options or SAFE_START)


def test_max_cycles():
    from pettingzoo.utils import parallel_to_aec

    max_cycles_test(
        types.SimpleNamespace(
            parallel_env=_SafeStartEnv,
            env=lambda **kwargs: parallel_to_aec(_SafeStartEnv(**kwargs)),
        )
    )


def test_max_cycles_attribute_rebuilds_config_and_pickle():
    game = parallel_env()
    game.max_cycles = 7
    assert game.config.max_cycles == 7
    assert game.config.horizon == pytest.approx(0.35)
    assert pickle.loads(pickle.dumps(game)).config.max_cycles == 7
    with pytest.raises(ValueError, match="max_cycles"):
        game.max_cycles = 0
    assert game.max_cycles == 7


def test_module_docstring_doctest():
    failures, tried = doctest.testmod(corner_tracking, verbose=False)
    assert tried > 0
    assert failures == 0


def test_registration():
    par = pettingzoo.make("parallel", "corner_env/corner_tracking_v1", corner_angle=1.0)
    assert isinstance(par, raw_env)
    assert par.config.corner_angle == 1.0
    aec = pettingzoo.make("aec", "corner_env/corner_tracking_v1", max_cycles=9)
    assert isinstance(aec, pettingzoo.AECEnv)
    assert aec.unwrapped.config.max_cycles == 9
    for role in ("Pursuer", "Evader"):
        single = gymnasium.make(f"corner_env/CornerTracking{role}-v1", corner_angle=2.0)
        assert single.unwrapped.role == role.lower()
        assert single.unwrapped.config.corner_angle == 2.0
        single.reset(seed=0)
        single.close()


def test_metadata():
    game = parallel_env(dt=0.1)
    assert game.metadata["name"] == "corner_tracking_v1"
    assert game.metadata["is_parallelizable"] is True
    assert set(game.metadata["render_modes"]) == {"human", "rgb_array"}
    assert game.metadata["render_fps"] == 10
    assert raw_env.metadata["render_fps"] == 20  # the class-level dict is left alone


# --- observations, state, infos ---------------------------------------------------------------


def test_observation_layout_and_decoding():
    config = GameConfig(arena_half_width=8.0, max_cycles=40, dt=0.1)
    game = parallel_env(arena_half_width=8.0, max_cycles=40, dt=0.1)
    observations, infos = game.reset(options={"pursuer": (2.0, -3.0), "evader": (-1.0, 2.5)})
    step = {"pursuer": np.array([1.0, 0.0], np.float32), "evader": np.array([0.0, -1.0])}
    for _ in range(3):
        observations, _, _, _, infos = game.step(step)
    obs = observations["pursuer"]
    assert obs.dtype == np.float32
    assert obs.shape == (rules.OBSERVATION_SIZE,)
    np.testing.assert_array_equal(obs, observations["evader"])
    assert obs is not observations["evader"]  # one agent's copy can be changed alone
    assert game.observation_space("pursuer").contains(obs)
    np.testing.assert_array_equal(game.state(), obs)
    seen = decode_observation(obs, config)
    np.testing.assert_allclose(seen.pursuer, (2.0 + 3 * 0.1, -3.0), atol=1e-5)
    np.testing.assert_allclose(seen.evader, (-1.0, 2.5 - 3 * 0.06), atol=1e-5)
    np.testing.assert_allclose(seen.pursuer_start, (2.0, -3.0), atol=1e-6)
    np.testing.assert_allclose(seen.evader_start, (-1.0, 2.5), atol=1e-6)
    assert seen.time == pytest.approx(0.3, abs=1e-6)
    assert seen.los is True
    info = infos["pursuer"]
    assert info == infos["evader"]
    assert set(info) >= {"los", "time", "outcome", "pursuer_position", "evader_position"}
    assert info["time"] == pytest.approx(0.3)
    assert info["outcome"] is None
    np.testing.assert_allclose(info["pursuer_position"], seen.pursuer, atol=1e-5)
    np.testing.assert_allclose(info["evader_position"], seen.evader, atol=1e-5)


def test_decode_rejects_wrong_shape():
    with pytest.raises(ValueError, match=r"shape \(10,\)"):
        decode_observation(np.zeros(9), GameConfig())
    with pytest.raises(ValueError, match=r"shape \(N, 10\)"):
        rules.decode_observations(np.zeros(10), GameConfig())
    with pytest.raises(ValueError, match=r"shape \(N, 10\)"):
        rules.observed_steps(np.zeros((3, 9)), GameConfig())


def test_codec_of_one_game_and_of_many_agree_with_the_env():
    """The env's observations, stacked, decode row for row as one at a time, and encode back
    (the N-game encoder from the decoded world positions) to the very same float32 rows."""
    game = parallel_env(arena_half_width=8.0, max_cycles=40, dt=0.1, corner_angle=2.0)
    config = game.config
    rows, steps = [], []
    observations, _ = game.reset(seed=3)
    for k in range(6):
        rows.append(observations["pursuer"])
        steps.append(k)
        observations, *_ = game.step({"pursuer": [0.3, -1.0], "evader": [-1.0, 0.2]})
        if not game.agents:
            break
    stacked = np.stack(rows)
    many = rules.decode_observations(stacked, config)
    for k, row in enumerate(rows):
        one = rules.decode_observation(row, config)
        for field in ("pursuer", "evader", "pursuer_start", "evader_start"):
            assert getattr(many, field)[k].tolist() == getattr(one, field).tolist()
        assert many.time[k] == one.time and bool(many.los[k]) is one.los
    assert rules.observed_steps(stacked, config).tolist() == steps
    encoded = np.empty_like(stacked)
    positions = np.stack([many.pursuer, many.evader], axis=1)
    starts = np.stack([many.pursuer_start, many.evader_start], axis=1)
    scale = 1.0 / config.arena_half_width
    rules.encode_observations(
        positions, starts, np.array(steps), many.los, scale, config.max_cycles, encoded
    )
    np.testing.assert_allclose(encoded, stacked, rtol=0, atol=1e-7)
    assert encoded[:, rules.TIME].tolist() == stacked[:, rules.TIME].tolist()
    assert encoded[:, rules.LOS].tolist() == stacked[:, rules.LOS].tolist()


def test_scoring_rules():
    """A broken sight line scores 0 and ends the game even in S*; S* pays the rest of the
    horizon only where the game terminates there; the horizon's last step truncates."""
    assert rules.score_step(False, True, True, 5, 10, 0.5) == (0.0, rules.ESCAPED)
    assert rules.score_step(True, True, True, 4, 10, 0.5) == (3.5, rules.PURSUER_IN_STAR)
    assert rules.score_step(True, True, False, 4, 10, 0.5) == (0.5, rules.RUNNING)
    assert rules.score_step(True, False, True, 10, 10, 0.5) == (0.5, rules.TIMEOUT)
    assert rules.score_step(True, True, True, 10, 10, 0.5) == (0.5, rules.PURSUER_IN_STAR)
    assert [rules.is_terminated(code) for code in range(4)] == [False, True, True, False]
    assert [rules.is_truncated(code) for code in range(4)] == [False, False, False, True]
    assert rules.OUTCOMES[rules.ESCAPED] == "escaped"
    # S*: the closed wedge [0, corner_angle]; both of its edges belong to it.
    alpha = 2.0
    sin, cos = math.sin(alpha), math.cos(alpha)
    assert rules.in_star(1.0, 0.0, sin, cos) and rules.in_star(cos, sin, sin, cos)
    assert not rules.in_star(1.0, -1e-9, sin, cos) and not rules.in_star(-1.0, 0.1, sin, cos)


def test_long_commands_are_scaled_to_top_speed():
    game = parallel_env()
    game.reset(options={"pursuer": (2.0, -3.0), "evader": (-2.0, 3.0)})
    _, _, _, _, infos = game.step({"pursuer": [5.0, 5.0], "evader": [0.3, -0.4]})
    moved_pursuer = np.subtract(infos["pursuer"]["pursuer_position"], (2.0, -3.0))
    moved_evader = np.subtract(infos["pursuer"]["evader_position"], (-2.0, 3.0))
    np.testing.assert_allclose(moved_pursuer, 0.05 * np.array([1, 1]) / math.sqrt(2), atol=1e-12)
    np.testing.assert_allclose(moved_evader, 0.05 * 0.6 * np.array([0.3, -0.4]), atol=1e-12)


# --- rewards and episode end ---------------------------------------------------------------------


def _returns(history):
    pursuer = sum(rewards["pursuer"] for rewards, *_ in history)
    evader = sum(rewards["evader"] for rewards, *_ in history)
    return pursuer, evader


def test_escape_return_is_tracking_time():
    game = parallel_env()
    # The pursuer stands below the obstacle; the evader drops towards E1 and out of sight.
    game.reset(options={"pursuer": (4.0, -1.0), "evader": (-2.0, 1.0)})
    history = play(game, lambda _: {"pursuer": [0.0, 0.0], "evader": [0.0, -1.0]})
    rewards, terminations, truncations, infos = history[-1]
    assert terminations == {"pursuer": True, "evader": True}
    assert truncations == {"pursuer": False, "evader": False}
    assert infos["pursuer"]["outcome"] == "escaped"
    assert infos["pursuer"]["los"] is False
    assert rewards["pursuer"] == 0.0
    # Sight breaks once the evader's polar angle passes the pursuer's plus pi: y < 2 tan(atan(1/4)).
    expected_steps = math.ceil((1.0 - 0.5) / (0.6 * 0.05))
    assert len(history) == expected_steps
    pursuer_return, evader_return = _returns(history)
    assert pursuer_return == pytest.approx((expected_steps - 1) * 0.05)
    assert evader_return == -pursuer_return
    assert game.agents == []
    assert game.state()[rules.LOS] == 0.0  # the observation's sight entry
    assert decode_observation(game.state(), game.config).los is False


def test_star_entry_pays_the_rest_of_the_horizon():
    game = parallel_env(max_cycles=100)
    game.reset(options={"pursuer": (3.0, -0.49), "evader": (-2.0, 3.0)})
    history = play(game, lambda _: {"pursuer": [0.0, 1.0], "evader": [0.0, 0.0]})
    assert len(history) == 10  # the first step that reaches y >= 0 at 1.0 * 0.05 per step
    rewards, terminations, _, infos = history[-1]
    assert infos["pursuer"]["outcome"] == "pursuer_in_star"
    assert terminations["pursuer"]
    assert rewards["pursuer"] == pytest.approx((100 - 9) * 0.05)
    pursuer_return, evader_return = _returns(history)
    assert pursuer_return == pytest.approx(game.config.horizon)
    assert evader_return == pytest.approx(-game.config.horizon)


def test_start_in_star_ends_on_first_step_with_the_horizon():
    game = parallel_env(max_cycles=30)
    game.reset(options={"pursuer": (2.0, 2.0), "evader": (-2.0, 3.0)})
    history = play(game, lambda _: STILL)
    assert len(history) == 1
    assert history[0][0]["pursuer"] == pytest.approx(30 * 0.05)


def test_timeout_is_truncation_with_full_return():
    game = parallel_env(max_cycles=25)
    game.reset(options=SAFE_START)
    history = play(game, lambda _: STILL)
    assert len(history) == 25
    _, terminations, truncations, infos = history[-1]
    assert truncations == {"pursuer": True, "evader": True}
    assert terminations == {"pursuer": False, "evader": False}
    assert infos["pursuer"]["outcome"] == "timeout"
    assert all(not t for _, _, trunc, _ in history[:-1] for t in trunc.values())
    assert _returns(history)[0] == pytest.approx(25 * 0.05)


def test_star_does_not_end_the_game_when_switched_off():
    game = parallel_env(max_cycles=40, terminate_in_star=False)
    game.reset(options={"pursuer": (3.0, -0.49), "evader": (-2.0, 3.0)})
    history = play(game, lambda _: {"pursuer": [0.0, 1.0], "evader": [0.0, 0.0]})
    assert len(history) == 40
    assert history[-1][3]["pursuer"]["outcome"] == "timeout"
    assert all(rewards["pursuer"] == 0.05 for rewards, *_ in history)


def test_random_starts_follow_the_rules():
    alpha = 2.2
    game = parallel_env(corner_angle=alpha, pursuer_distance=(2.0, 3.0), evader_distance=(1.0, 1.5))
    for seed in range(200):
        _, infos = game.reset(seed=seed)
        p = np.array(infos["pursuer"]["pursuer_position"])
        e = np.array(infos["pursuer"]["evader_position"])
        assert 2.0 <= np.hypot(*p) <= 3.0
        assert 1.0 <= np.hypot(*e) <= 1.5
        for point in (p, e):
            assert _signed_distance_to_obstacle(point, alpha) > 0.0
        assert not _in_closed_star(p, alpha)
        assert infos["pursuer"]["los"]
        assert _segment_depth(p, e, alpha) < corner_env.LOS_TOLERANCE


def test_random_starts_cover_both_sides_of_the_corner():
    game = parallel_env()
    lower = upper = 0
    for seed in range(100):
        _, infos = game.reset(seed=seed)
        x, y = infos["pursuer"]["pursuer_position"]
        lower += y < 0.0
        upper += x < 0.0
    assert lower > 20
    assert upper > 20


# --- determinism -----------------------------------------------------------------------------


def _trajectory(game, seed, steps=150):
    _, infos = game.reset(seed=seed)
    rng = np.random.default_rng(seed)
    positions = [(infos["pursuer"]["pursuer_position"], infos["pursuer"]["evader_position"])]
    for _ in range(steps):
        if not game.agents:
            break
        actions = {agent: rng.uniform(-1.2, 1.2, 2) for agent in game.agents}
        _, _, _, _, infos = game.step(actions)
        positions.append(
            (infos["pursuer"]["pursuer_position"], infos["pursuer"]["evader_position"])
        )
    return positions


def test_same_seed_same_actions_bit_identical():
    # A small arena, so that random play runs into the walls and the obstacle often.
    small = {"arena_half_width": 3.0, "pursuer_distance": (0.5, 2.5), "evader_distance": (0.5, 2.5)}
    first, second = parallel_env(**small), parallel_env(**small)
    # A few episodes on `second` first: nothing may carry over from one episode to the next.
    for seed in range(3):
        _trajectory(second, seed + 100)
    for seed in range(5):
        assert _trajectory(first, seed) == _trajectory(second, seed)


def test_different_seeds_differ():
    game = parallel_env()
    assert _trajectory(game, 1, steps=5) != _trajectory(game, 2, steps=5)


# --- bad input -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"corner_angle": 0.0}, "corner_angle"),
        ({"corner_angle": math.pi}, "corner_angle"),
        ({"corner_angle": -1.0}, "corner_angle"),
        ({"corner_angle": float("nan")}, "corner_angle"),
        ({"corner_angle": "wide"}, "corner_angle"),
        ({"pursuer_speed": 0.0}, "pursuer_speed"),
        ({"pursuer_speed": float("inf")}, "pursuer_speed"),
        ({"evader_speed": -0.6}, "evader_speed"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"max_cycles": 2.5}, "max_cycles"),
        ({"max_cycles": True}, "max_cycles"),
        ({"arena_half_width": -10.0}, "arena_half_width"),
        ({"terminate_in_star": "yes"}, "terminate_in_star"),
        ({"pursuer_distance": (3.0, 2.0)}, "pursuer_distance"),
        ({"pursuer_distance": (0.0, 2.0)}, "pursuer_distance"),
        ({"evader_distance": (1.0, 10.01)}, "evader_distance"),
        ({"evader_distance": 3.0}, "evader_distance"),
        ({"evader_distance": (1.0, float("nan"))}, "evader_distance"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"render_mode": 1}, "render_mode"),
        # Accepted once and broken later: each now names its allowed range.
        ({"dt": 5e-324}, r"dt must be a positive number in \[1e-06, 1000\] seconds"),
        ({"dt": 1e307}, r"dt must be a positive number in \[1e-06, 1000\] seconds"),
        (
            {"arena_half_width": 1e300},
            r"arena_half_width must be a positive number in \[0.001, 10000\]",
        ),
        (
            {"arena_half_width": 1e-4},
            r"arena_half_width must be a positive number in \[0.001, 10000\]",
        ),
        (
            {"corner_angle": 1e-9},
            r"corner_angle must lie in \(0, pi\), at least 0.001 from.*\[0.001, pi - 0.001\]",
        ),
        (
            {"corner_angle": math.pi - 1e-9},
            r"corner_angle must lie in \(0, pi\), at least 0.001 from.*\[0.001, pi - 0.001\]",
        ),
        ({"pursuer_speed": 1e7}, r"pursuer_speed must be a positive number in \[1e-06, 1e\+06\]"),
        ({"evader_speed": 1e-7}, r"evader_speed must be a positive number in \[1e-06, 1e\+06\]"),
        ({"dt": 10**400}, "dt must be finite"),
        (
            {"max_cycles": 10**10},
            r"max_cycles must be a whole number.*\[1, 1000000000\]",
        ),
        ({"evader_distance": (1e-12, 1e-10)}, "evader_distance.*high > CONTACT_GAP"),
        ({"evader_distance": "ab"}, "evader_distance must be a pair"),
    ],
)
def test_bad_construction_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        parallel_env(**kwargs)


def test_config_normalises_types():
    config = GameConfig(
        corner_angle=np.float32(1.0), max_cycles=np.int64(20), evader_distance=[1, 2]
    )
    assert type(config.corner_angle) is float
    assert type(config.max_cycles) is int
    assert config.evader_distance == (1.0, 2.0)
    assert config.horizon == pytest.approx(1.0)
    assert config.speed_ratio == pytest.approx(0.6)


def _snapshot(game):
    return (game.state().tobytes(), list(game.agents), game.np_random.bit_generator.state)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        ({"pursuer": [0.0, float("nan")], "evader": [0.0, 0.0]}, "'pursuer'.*finite"),
        ({"pursuer": [0.0, 0.0], "evader": [float("inf"), 0.0]}, "'evader'.*finite"),
        ({"pursuer": [0.0, 0.0, 0.0], "evader": [0.0, 0.0]}, r"'pursuer'.*shape \(2,\)"),
        ({"pursuer": [[0.0, 0.0]], "evader": [0.0, 0.0]}, r"'pursuer'.*shape \(2,\)"),
        ({"pursuer": 1.0, "evader": [0.0, 0.0]}, r"'pursuer'.*shape \(2,\)"),
        ({"pursuer": [0.0, 0.0], "evader": ["up", "left"]}, "'evader'.*2 finite real numbers"),
        ({"pursuer": [0.0, 0.0], "evader": [1j, 0.0]}, "'evader'.*2 finite real numbers"),
        ({"pursuer": [0.0, [1.0, 2.0]], "evader": [0.0, 0.0]}, "'pursuer'"),
        ({"pursuer": [0.0, 0.0]}, "'evader'"),
        ({"evader": [0.0, 0.0]}, "'pursuer'"),
        ({"pursuer": [0.0, 0.0], "evader": [0.0, 0.0], "referee": [0.0, 0.0]}, "referee"),
        ([[0.0, 0.0], [0.0, 0.0]], "dict"),
        # Taken before as numbers: only real numbers are actions.
        ({"pursuer": ["1", "2"], "evader": [0.0, 0.0]}, "'pursuer'.*2 finite real numbers"),
        ({"pursuer": [True, False], "evader": [0.0, 0.0]}, "'pursuer'.*2 finite real numbers"),
        ({"pursuer": [0.5, True], "evader": [0.0, 0.0]}, "'pursuer'.*2 finite real numbers"),
        ({"pursuer": np.array([True, False]), "evader": STILL["evader"]}, "'pursuer'.*2 finite"),
        ({"pursuer": np.array(["1", "2"]), "evader": STILL["evader"]}, "'pursuer'.*2 finite"),
        (
            {"pursuer": np.ma.masked_array([1.0, 0.0], mask=[True, False]), "evader": [0, 0]},
            "'pursuer'.*2 finite real numbers",
        ),
        ({"pursuer": [0.0, 0.0], "evader": None}, "'evader'.*2 finite real numbers.*got None"),
        ({"pursuer": {"x": 1.0, "y": 0.0}, "evader": [0, 0]}, "'pursuer'.*2 finite real numbers"),
        ({"pursuer": object(), "evader": [0.0, 0.0]}, "'pursuer'.*2 finite real numbers"),
        ({"pursuer": np.zeros(3), "evader": [0.0, 0.0]}, r"'pursuer'.*got shape \(3,\)"),
        ({"pursuer": [10**400, 0], "evader": [0.0, 0.0]}, "'pursuer'.*finite"),
    ],
)
def test_bad_actions_raise_and_leave_state_untouched(actions, message):
    game, reference = parallel_env(), parallel_env()
    for g in (game, reference):
        g.reset(seed=3)
        g.step({"pursuer": [0.5, 0.5], "evader": [-0.5, 0.2]})
    before = _snapshot(game)
    with pytest.raises(ValueError, match=message):
        game.step(actions)
    assert _snapshot(game) == before
    valid = {"pursuer": [0.0, 1.0], "evader": [1.0, 0.0]}
    assert game.step(valid)[4] == reference.step(valid)[4]


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"pursuer": (-2.0, -2.0), "evader": (-2.0, 3.0)}, "'pursuer'.*in the obstacle"),
        ({"pursuer": (2.0, -2.0), "evader": (-2.0, 0.0)}, "'evader'.*in the obstacle.*edges"),
        ({"pursuer": (0.0, 0.0)}, "'pursuer'.*in the obstacle.*corner"),
        ({"pursuer": (12.0, -2.0)}, "'pursuer'.*outside the arena"),
        ({"evader": (-2.0, 10.01)}, "'evader'.*outside the arena"),
        ({"pursuer": (2.0, -2.0), "evader": (-2.0, 1.0)}, "do not see each other"),
        ({"pursuer": (2.0, float("nan"))}, "'pursuer'.*finite"),
        ({"pursuer": (1.0, 2.0, 3.0)}, "'pursuer'.*2 finite real numbers"),
        ({"evader": "corner"}, "'evader'.*2 finite real numbers"),
        ("pursuer at (1, 2)", "options must be a dict"),
        ({"pursuer": ("1", "-2")}, "'pursuer'.*2 finite real numbers"),
        ({"pursuer": (True, -2.0)}, "'pursuer'.*2 finite real numbers"),
        ({"evader": {"x": -1.0, "y": 2.0}}, "'evader'.*2 finite real numbers"),
        ({"evader": np.ma.masked_array([-1.0, 2.0], mask=[False, True])}, "'evader'.*2 finite"),
        ({"evader": (-1.0, 10**400)}, "'evader'.*finite"),
        ({"evader": (-10.0, 2.0)}, "'evader'.*on a wall"),
        ({"evader": (-2.0, 1e-10)}, "'evader'.*within CONTACT_GAP"),
    ],
)
def test_bad_reset_options_raise_and_leave_state_untouched(options, message):
    game = parallel_env()
    game.reset(seed=5)
    game.step({"pursuer": [0.5, 0.5], "evader": [-0.5, 0.2]})
    before = _snapshot(game)
    with pytest.raises(ValueError, match=message):
        game.reset(seed=9, options=options)
    assert _snapshot(game) == before


def test_unknown_reset_options_are_ignored():
    # PettingZoo's API checkers pass {"options": 1}; only "pursuer" and "evader" mean anything.
    game = parallel_env()
    assert game.reset(seed=2, options={"options": 1})[1] == game.reset(seed=2)[1]


def test_one_given_start_keeps_the_other_random_and_in_sight():
    game = parallel_env()
    for seed in range(20):
        _, infos = game.reset(seed=seed, options={"evader": (-3.0, 1.0)})
        assert infos["pursuer"]["evader_position"] == (-3.0, 1.0)
        assert infos["pursuer"]["los"]
        p = np.array(infos["pursuer"]["pursuer_position"])
        assert _segment_depth(p, np.array([-3.0, 1.0]), math.pi / 2) < corner_env.LOS_TOLERANCE


def test_step_outside_an_episode_is_an_error():
    game = parallel_env(max_cycles=1)
    with pytest.raises(ValueError, match="reset"):
        game.step(STILL)
    with pytest.raises(ValueError, match="reset"):
        game.state()
    game.reset(options=SAFE_START)
    game.step(STILL)
    with pytest.raises(ValueError, match="episode is over"):
        game.step(STILL)


def test_unknown_agent_space_is_an_error():
    with pytest.raises(ValueError, match="agent must be one of"):
        parallel_env().observation_space("referee")


# --- pickling --------------------------------------------------------------------------------


def test_pickle_round_trips_construction_arguments():
    game = parallel_env(corner_angle=1.2, evader_speed=0.9, render_mode="rgb_array")
    game.reset(seed=0)
    copy = pickle.loads(pickle.dumps(game))
    assert copy.config == game.config
    assert copy.render_mode == "rgb_array"
    assert _trajectory(copy, 4, steps=20) == _trajectory(game, 4, steps=20)
    aec = pickle.loads(pickle.dumps(env(corner_angle=0.8)))
    assert aec.unwrapped.config.corner_angle == 0.8


# --- rendering -----------------------------------------------------------------------------


def _pixel(frame, point, half_width, spread=0):
    """Colours at the pixel showing world `point`, and its neighbours up to `spread` pixels away."""
    size = frame.shape[0]
    column = round((point[0] + half_width) * size / (2 * half_width))
    row = round((half_width - point[1]) * size / (2 * half_width))
    block = frame[row - spread : row + spread + 1, column - spread : column + spread + 1]
    return {tuple(int(v) for v in pixel) for pixel in block.reshape(-1, 3)}


def test_rgb_frame_shows_obstacle_star_sight_line_and_bar():
    colours = render._COLOURS
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": (4.0, -1.0), "evader": (-2.0, 1.0)})
    frame = game.render()
    assert frame.dtype == np.uint8
    assert frame.shape == (render.WINDOW_SIZE, render.WINDOW_SIZE, 3)
    assert _pixel(frame, (-5.0, -5.0), 10.0) == {colours["obstacle"]}
    assert _pixel(frame, (7.0, 8.0), 10.0) == {colours["star"]}
    assert colours["sight"] in _pixel(frame, (2.5, -0.5), 10.0, spread=1)  # on the sight line
    assert colours["bar"] not in _pixel(frame, (7.0, 8.0), 10.0, spread=3)

    for _ in range(10):
        game.step({"pursuer": [0.0, 0.0], "evader": [0.0, -1.0]})
    frame = game.render()
    # The bar, from the closed form: the tangent from the corner to the disc of radius 0.6 * t.
    t, e0 = 0.5, np.array([-2.0, 1.0])
    bar = math.atan2(e0[1], e0[0]) + math.asin(0.6 * t / np.hypot(*e0))
    on_bar = 6.0 * np.array([math.cos(bar - math.pi), math.sin(bar - math.pi)])
    assert colours["bar"] in _pixel(frame, on_bar, 10.0, spread=1)
    assert colours["bar"] not in _pixel(frame, on_bar + np.array([0.0, 0.3]), 10.0, spread=1)

    play(game, lambda _: {"pursuer": [0.0, 0.0], "evader": [0.0, -1.0]})
    frame = game.render()
    p, e = game.state()[0:2] * 10.0, game.state()[2:4] * 10.0
    assert colours["blocked"] in _pixel(frame, p + 0.3 * (e - p), 10.0, spread=1)
    assert colours["sight"] not in {
        c for q in (0.2, 0.5, 0.8) for c in _pixel(frame, p + q * (e - p), 10.0, 1)
    }
    game.close()


def test_bar_for_a_pursuer_above_the_obstacle_is_the_mirror_image():
    # The lower-component game of the test above, reflected about S*'s bisector (for a right
    # angle: x and y swapped). Its bar must be the reflected bar.
    colours = render._COLOURS
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": (-1.0, 4.0), "evader": (1.0, -2.0)})
    for _ in range(10):
        game.step({"pursuer": [0.0, 0.0], "evader": [-1.0, 0.0]})
    frame = game.render()
    t, e0 = 0.5, np.array([-2.0, 1.0])
    bar = math.atan2(e0[1], e0[0]) + math.asin(0.6 * t / np.hypot(*e0))
    x, y = 6.0 * np.array([math.cos(bar - math.pi), math.sin(bar - math.pi)])
    assert colours["bar"] in _pixel(frame, np.array([y, x]), 10.0, spread=1)
    assert colours["bar"] not in _pixel(frame, np.array([x, y]), 10.0, spread=1)


def test_render_without_mode_warns_and_returns_none():
    game = parallel_env()
    game.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert game.render() is None


def test_human_render_draws_each_step_headless():
    game = parallel_env(render_mode="human", max_cycles=3)
    game.reset(options=SAFE_START)
    assert game.render() is None
    play(game, lambda _: STILL)
    game.close()
    game.close()  # closing twice is harmless


# --- independent closed forms used above -------------------------------------------------------


def _edge_units(alpha):
    return np.array([-1.0, 0.0]), np.array([math.cos(math.pi + alpha), math.sin(math.pi + alpha)])


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _segment_depth(p, e, alpha):
    """How far the segment p-e reaches into the obstacle wedge: max over the segment of
    min(cross(u1, x), cross(x, u2)), the distances past the two edge lines (negative: outside)."""
    u1, u2 = _edge_units(alpha)
    f0, f1 = _cross(u1, p), _cross(u1, e)
    g0, g1 = _cross(p, u2), _cross(e, u2)
    candidates = [np.minimum(f0, g0), np.minimum(f1, g1)]
    denominator = (f1 - f0) - (g1 - g0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip((g0 - f0) / denominator, 0.0, 1.0)
    s = np.where(np.isfinite(s), s, 0.0)
    candidates.append(np.minimum(f0 + s * (f1 - f0), g0 + s * (g1 - g0)))
    return np.max(candidates, axis=0)


def _signed_distance_to_obstacle(point, alpha):
    u1, u2 = _edge_units(alpha)
    inside = _cross(u1, point) >= 0 and _cross(point, u2) >= 0
    distances = []
    for u in (u1, u2):
        along = max(0.0, float(point @ u))
        distances.append(float(np.hypot(*(point - along * u))))
    return -min(_cross(u1, point), _cross(point, u2)) if inside else min(distances)


def _in_closed_star(point, alpha):
    return point[1] >= 0 and math.sin(alpha) * point[0] - math.cos(alpha) * point[1] >= 0


# --- the AEC form's checks, copies mid-episode, the documented constants -------------------------


@pytest.mark.parametrize("bad", [[float("nan"), 0.0], None, "up", [True, False]])
@pytest.mark.parametrize("who", ["pursuer", "evader"])
def test_aec_refuses_a_bad_action_at_the_step_that_gives_it(bad, who):
    """Regression: a bad action from the first agent of a cycle was refused only at the next
    agent's step, and then at every step until reset()."""
    game, reference = env(), env()
    for g in (game, reference):
        g.reset(seed=4)
    good = {"pursuer": [0.2, 0.1], "evader": [-0.3, 0.4]}
    if who == "evader":
        for g in (game, reference):
            g.step(good["pursuer"])
    with pytest.raises(ValueError, match=f"action for '{who}'"):
        game.step(bad)
    assert game.agent_selection == who
    for agent in ("pursuer", "evader")[(who == "evader") :]:
        for g in (game, reference):
            g.step(good[agent])
    assert game.unwrapped.state().tobytes() == reference.unwrapped.state().tobytes()
    assert game.rewards == reference.rewards


def _copy_by_pickle(game):
    return pickle.loads(pickle.dumps(game))


@pytest.mark.parametrize("copier", [_copy_by_pickle, copy.deepcopy], ids=["pickle", "deepcopy"])
def test_a_copy_made_mid_episode_goes_on_with_it(copier):
    """Regression: pickle or deepcopy gave a fresh env, whose state() raised."""
    game = parallel_env(corner_angle=1.1, max_cycles=60, terminate_in_star=False)
    game.reset(seed=8)
    rng = np.random.default_rng(0)
    for _ in range(5):
        game.step({agent: rng.uniform(-1, 1, 2) for agent in game.agents})
    twin = copier(game)
    assert twin.state().tobytes() == game.state().tobytes()
    assert twin.agents == game.agents
    while game.agents:
        actions = {agent: rng.uniform(-1, 1, 2) for agent in game.agents}
        (seen, *rest), (seen_twin, *rest_twin) = game.step(actions), twin.step(actions)
        assert seen_twin["pursuer"].tobytes() == seen["pursuer"].tobytes()
        assert rest_twin == rest  # rewards, terminations, truncations, infos
    assert twin.agents == [] and twin._outcome == game._outcome
    # The generator came along too: the next random starts are the same.
    assert twin.reset()[1] == game.reset()[1]
    assert copier(parallel_env()).agents == []  # a copy before any reset is a fresh env


def test_an_aec_copy_made_between_two_agents_steps_goes_on_with_the_cycle():
    game = env(corner_angle=1.3)
    game.reset(seed=2)
    game.step([0.5, -0.5])  # the pursuer's action, held until the evader's
    twin = _copy_by_pickle(game)
    for g in (game, twin):
        g.step([0.1, 0.9])
    assert twin.agent_selection == game.agent_selection
    assert twin.unwrapped.state().tobytes() == game.unwrapped.state().tobytes()


def test_documented_constants_keep_their_documented_values():
    """The tests read LOS_TOLERANCE and CONTACT_GAP from the code; docs/environment.md and the
    module docstring state their values, and these pin them."""
    assert corner_env.LOS_TOLERANCE == 1e-6
    assert corner_env.CONTACT_GAP == 1e-9
    assert world.MAX_SLIDES == 3
    assert world.PYMUNK_SCALE == 2.0**20
    from corner_env import config

    assert config.MIN_CORNER_ANGLE == 1e-3
    assert config.ARENA_HALF_WIDTH_RANGE == (1e-3, 1e4)
    assert config.SPEED_RANGE == (1e-6, 1e6)
    assert config.DT_RANGE == (1e-6, 1e3)
    assert config.MAX_CYCLES_LIMIT == 10**9
    page = (Path(__file__).parent.parent / "docs" / "environment.md").read_text()
    assert "`CONTACT_GAP = 1e-9`" in page and "`LOS_TOLERANCE = 1e-6`" in page


@pytest.mark.parametrize("seed", [None, 3])
def test_a_reset_with_no_random_start_to_be_found_changes_nothing(seed):
    """Pursuer starts within 2e-9 of the corner, outside S*, of a wedge this wide: none keeps
    CONTACT_GAP from the obstacle, so reset gives up; the episode and the generator stay."""
    game = parallel_env(corner_angle=3.0, pursuer_distance=(1.5e-9, 2e-9))
    game.reset(seed=5, options={"pursuer": (4.0, 1.0), "evader": (-1.0, 4.0)})
    game.step({"pursuer": [0.5, 0.5], "evader": [-0.5, 0.2]})
    before = _snapshot(game)
    with pytest.raises(ValueError, match="no random start found"):
        game.reset(seed=seed)
    assert _snapshot(game) == before


@pytest.mark.parametrize("corner_angle", [0.3, 0.6 * math.pi, 0.78 * math.pi, 2.9])
def test_the_render_fills_the_obstacle_and_s_star_to_the_arenas_corners(corner_angle):
    """Pixels well inside the obstacle (polar angles in (pi, pi + corner_angle)) are drawn in its
    colour and pixels well inside S* (polar angles in (0, corner_angle)) in S*'s, out to the
    arena's corners: the clipped wedge keeps the arena corners it spans (a corner's angle taken
    wrong drops one, and a triangle of the obstacle is drawn as free space). Past 3 pi / 4 the
    obstacle's wedge takes in the arena's lower right corner and S*, the obstacle turned by pi,
    the upper left one."""
    palette = corner_env.colours
    game = parallel_env(render_mode="rgb_array", corner_angle=corner_angle)
    half = game.config.arena_half_width
    # The agents and what is drawn about them (the reachable disc, the sight line) near the
    # corner, either side of the obstacle's edge along the negative x-axis; the bar runs beside
    # that edge, in neither region.
    game.reset(options={"pursuer": (-0.6, 0.1), "evader": (0.6, -0.05)})
    frame = render.render_frame(game)
    view = render._arena_view(game.config)
    side = np.linspace(-0.97 * half, 0.97 * half, 60)
    x, y = (a.ravel() for a in np.meshgrid(side, side))
    far = np.hypot(x, y) > 3.0  # clear of the agents, the disc and the legend's corner
    angle = np.mod(np.arctan2(y, x), 2 * math.pi)
    rows = ((view.top - y) * view.pixels_per_unit).astype(int)
    cols = ((x - view.left) * view.pixels_per_unit).astype(int)
    legend = (rows < render.LEGEND_HEIGHT) | (rows > render.WINDOW_SIZE - 60)
    for inside, colour in (
        ((angle > math.pi + 0.05) & (angle < math.pi + corner_angle - 0.05), palette.OBSTACLE),
        ((angle > 0.05) & (angle < corner_angle - 0.05), palette.STAR),
    ):
        pick = inside & far & ~legend
        assert pick.sum() > 20
        drawn = np.all(frame[rows[pick], cols[pick]] == colour, axis=-1)
        assert drawn.mean() >= 0.98, (colour, drawn.mean())
    if corner_angle > 0.75 * math.pi:  # both arena corners, to the pixel
        assert _pixel(frame, (9.0, -9.5), 10.0) == {palette.OBSTACLE}
        assert _pixel(frame, (-9.0, 9.5), 10.0) == {palette.STAR}


def test_env_takes_its_parameters_from_game_config():
    """The env's defaults are GameConfig's, a given field overrides only itself, and a name that
    is no field is refused with the fields listed."""
    assert parallel_env().config == GameConfig()
    assert parallel_env(dt=0.1, corner_angle=2.0).config == GameConfig(dt=0.1, corner_angle=2.0)
    with pytest.raises(TypeError, match=r"unknown game parameters \['speed'\].*'corner_angle'"):
        parallel_env(speed=1.0)


# --- a limited sensing range ---------------------------------------------------------------------


@pytest.mark.parametrize("bad", [0, 0.0, -1.0, math.nan, "3", True, None])
def test_sensing_range_must_be_positive(bad):
    with pytest.raises(ValueError, match="sensing_range must be a positive number"):
        GameConfig(sensing_range=bad)
    assert GameConfig(sensing_range=math.inf) == GameConfig()
    assert GameConfig(sensing_range=np.float32(2.5)).sensing_range == 2.5


def test_a_finite_sensing_range_ends_the_game_once_the_evader_is_out_of_range():
    """Both agents on the x-axis, far from the obstacle, the evader running away along it: the
    sight line stays clear, and the game ends at the first step after which they are more than
    sensing_range apart (a closed form: the gap grows by evader_speed * dt a step)."""
    game = parallel_env(sensing_range=3.0, terminate_in_star=False)
    game.reset(options={"pursuer": (2.0, 5.0), "evader": (4.0, 5.0)})  # 2 apart, in range
    steps = 0
    while game.agents:
        _, rewards, terminations, _, infos = game.step({"pursuer": [0, 0], "evader": [1, 0]})
        steps += 1
    gap = 2.0
    expected = 0
    while gap <= 3.0:
        gap += 0.6 * 0.05
        expected += 1
    assert steps == expected
    assert infos["pursuer"]["outcome"] == "escaped" and rewards["pursuer"] == 0.0
    assert terminations["pursuer"]
    assert math.dist(infos["pursuer"]["pursuer_position"], infos["pursuer"]["evader_position"]) > 3
    # The same starts with an infinite range play to the horizon.
    unlimited = parallel_env(terminate_in_star=False, max_cycles=expected + 5)
    unlimited.reset(options={"pursuer": (2.0, 5.0), "evader": (4.0, 5.0)})
    for _ in range(expected + 5):
        *_, infos = unlimited.step({"pursuer": [0, 0], "evader": [1, 0]})
    assert infos["pursuer"]["outcome"] == "timeout"


def test_starts_respect_the_sensing_range():
    game = parallel_env(sensing_range=1.5)
    with pytest.raises(ValueError, match=r"farther apart than sensing_range = 1.5"):
        game.reset(options={"pursuer": (2.0, 5.0), "evader": (4.0, 5.0)})
    with pytest.raises(ValueError, match="the obstacle blocks the line"):
        game.reset(options={"pursuer": (0.3, -0.6), "evader": (-0.6, 0.3)})  # 1.27 apart
    for seed in range(40):
        _, infos = game.reset(seed=seed)
        info = infos["pursuer"]
        assert math.dist(info["pursuer_position"], info["evader_position"]) <= 1.5


def test_a_finite_sensing_range_is_drawn_around_the_pursuer():
    """A ring of the range's radius about the pursuer, and a legend row, only where the range is
    finite: the default game's frame has neither."""
    starts = {"pursuer": (2.0, -3.0), "evader": (3.0, -2.0)}
    frames = {}
    for sensing_range in (2.0, math.inf):
        game = parallel_env(render_mode="rgb_array", sensing_range=sensing_range)
        game.reset(options=starts)
        frames[sensing_range] = render.render_frame(game)
    view = render._arena_view(GameConfig())
    ring = corner_env.colours.PURSUER_TRAIL

    def near(frame: np.ndarray, x: float, y: float) -> bool:
        col = int((x - view.left) * view.pixels_per_unit)
        row = int((view.top - y) * view.pixels_per_unit)
        patch = frame[row - 2 : row + 3, col - 2 : col + 3].reshape(-1, 3)
        return bool((patch == ring).all(axis=1).any())

    for angle in (0.5, 2.0, 4.0):  # points on the ring, away from the evader and its start
        x, y = 2.0 + 2.0 * math.cos(angle), -3.0 + 2.0 * math.sin(angle)
        assert near(frames[2.0], x, y), angle
        assert not near(frames[math.inf], x, y), angle
    legend_rows = render.LEGEND_HEIGHT
    assert (frames[2.0][:legend_rows] != frames[math.inf][:legend_rows]).any()


@pytest.mark.parametrize("sensing_range", [math.inf, 2.5])
def test_a_config_record_is_strict_json_and_gives_the_config_back(sensing_range: float) -> None:
    config = corner_env.GameConfig(corner_angle=2.0, sensing_range=sensing_range)
    record = json.loads(json.dumps(config.to_record(), allow_nan=False))
    assert ("sensing_range" in record) == math.isfinite(sensing_range)
    assert corner_env.GameConfig(**record) == config


def test_the_speed_ratio_is_the_evaders_speed_over_the_pursuers() -> None:
    """a = v_e / v_p, the one speed parameter of the game: scaling both speeds leaves it."""
    config = GameConfig(pursuer_speed=2.0, evader_speed=1.5)
    assert config.speed_ratio == 0.75
    assert GameConfig(pursuer_speed=4.0, evader_speed=3.0).speed_ratio == config.speed_ratio
    assert GameConfig(pursuer_speed=0.5, evader_speed=2.0).speed_ratio == 4.0


def test_a_distance_range_within_contact_gap_of_the_corner_is_refused() -> None:
    """Every start keeps CONTACT_GAP from the obstacle, and a start's distance from the corner
    bounds its distance from the obstacle: a range reaching no farther than CONTACT_GAP (drawn
    uniformly, its top excluded) has no start, so the config refuses it; one a little farther has
    starts."""
    from corner_env.starts import draw_positions

    gap = corner_env.CONTACT_GAP
    rng = np.random.default_rng(0)
    for name in ("pursuer_distance", "evader_distance"):
        with pytest.raises(ValueError, match=f"{name} must be .*high > CONTACT_GAP"):
            GameConfig(**{name: (gap / 2, gap)})
    assert draw_positions(rng, 3.0, (gap / 2, gap), 1000, outside_star=False).size == 0
    config = GameConfig(pursuer_distance=(gap / 2, 4 * gap))
    assert draw_positions(rng, 3.0, config.pursuer_distance, 1000, outside_star=False).size > 0


def test_pursuer_starts_are_uniform_in_polar_angle_over_free_space_outside_s_star() -> None:
    """The pursuer's starting state: polar angle uniform over the two wedges of free space outside
    S*, (alpha - pi, 0) and (alpha, pi), each pi - alpha wide; only candidates within CONTACT_GAP of
    the obstacle's edges are dropped, so nearly every one is kept."""
    from corner_env.starts import draw_positions

    rng = np.random.default_rng(1)
    alpha, n = 1.2, 20000
    xy = draw_positions(rng, alpha, (1.0, 3.0), n, outside_star=True)
    assert len(xy) >= n - 2
    radius, angle = np.hypot(xy[:, 0], xy[:, 1]), np.arctan2(xy[:, 1], xy[:, 0])
    assert radius.min() >= 1.0 and radius.max() <= 3.0
    width = math.pi - alpha
    lower, upper = (alpha - math.pi < angle) & (angle < 0.0), (alpha < angle) & (angle < math.pi)
    assert (lower | upper).all()
    # Laid end to end the wedges are one interval of length 2 (pi - alpha): ten equal bins, each
    # within five standard deviations of n / 10.
    offset = np.where(lower, angle - (alpha - math.pi), width + angle - alpha)
    counts = np.histogram(offset, bins=10, range=(0.0, 2 * width))[0]
    assert np.abs(counts - len(xy) / 10).max() < 5 * math.sqrt(len(xy) * 0.1 * 0.9), counts


def test_a_start_exactly_contact_gap_from_the_obstacle_is_allowed_a_closer_one_refused() -> None:
    """A start keeps CONTACT_GAP from the obstacle, the draws' rule (`draw_positions` keeps a
    candidate at distance >= CONTACT_GAP): (gap, 0) of a right-angled corner lies exactly gap from
    the corner, its nearest point of the obstacle."""
    gap = corner_env.CONTACT_GAP
    game = parallel_env()
    game.reset(options={"pursuer": (4.0, -1.0), "evader": (gap, 0.0)})
    evader = decode_observation(game.state(), GameConfig()).evader
    assert evader == pytest.approx((gap, 0.0), rel=1e-6, abs=0.0)
    with pytest.raises(ValueError, match=r"'evader'.*within CONTACT_GAP"):
        game.reset(options={"pursuer": (4.0, -1.0), "evader": (0.99 * gap, 0.0)})


@pytest.mark.parametrize("pursuer", [(3.0, 0.0), (2.0, 2.0)])
def test_no_bar_is_drawn_for_a_pursuer_in_the_closed_s_star(pursuer) -> None:
    """S* is closed (`rules.in_star`): a pursuer on its edge along the x-axis, as inside it, sees
    the evader whatever it does, and no bar is drawn; outside S* the bar is."""
    bar = np.array(render._COLOURS["bar"])
    alpha = GameConfig().corner_angle
    frames = {}
    for where in (pursuer, (3.0, -0.5)):
        assert rules.in_star(*where, math.sin(alpha), math.cos(alpha)) == (where == pursuer)
        game = parallel_env(render_mode="rgb_array")
        game.reset(options={"pursuer": where, "evader": (-2.0, 1.0)})
        frames[where] = (game.render() == bar).all(axis=-1).sum()
        game.close()
    assert frames[pursuer] == 0
    assert frames[(3.0, -0.5)] > 100
