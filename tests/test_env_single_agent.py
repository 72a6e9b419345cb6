"""The single-agent Gymnasium view and the scripted default opponents."""

from __future__ import annotations

import doctest
import pickle

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from corner_env import (
    CornerRushEvader,
    GameConfig,
    SingleAgentEnv,
    StarSeekingPursuer,
    parallel_env,
)
from corner_env.starts import START_REDRAWS, StartSampler
from policies import BatchedWinnableStarts, WinnableRule, WinnableStarts, game_values
from policies import starts as starts_module
from policies.starts import MIN_VALUE, draw_winnable_start

SAFE_START = {"pursuer": (4.0, -1.0), "evader": (-1.0, 4.0)}


class Recorder:
    """An opponent that stands still and notes the order of reset() and act() calls."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def reset(self) -> None:
        self.calls.append("reset")

    def act(self, observation: np.ndarray) -> np.ndarray:
        assert observation.shape == (10,)
        self.calls.append("act")
        return np.zeros(2, dtype=np.float32)


def stand_still(observation: np.ndarray) -> np.ndarray:
    return np.zeros(2, dtype=np.float32)


@pytest.mark.parametrize("role", ["pursuer", "evader"])
@pytest.mark.parametrize("kwargs", [{}, {"corner_angle": 2.6, "max_cycles": 60}])
def test_gymnasium_check_env(role, kwargs):
    check_env(SingleAgentEnv(role, **kwargs), skip_render_check=True)


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_gymnasium_check_env_with_a_start_sampler(role):
    check_env(SingleAgentEnv(role, starts=WinnableStarts(role)), skip_render_check=True)


def test_gymnasium_check_env_through_make_with_render():
    single = gymnasium.make("corner_env/CornerTrackingEvader-v1", render_mode="rgb_array")
    check_env(single.unwrapped)
    frame = single.reset(seed=0) and single.render()
    assert frame.shape == (640, 640, 3)
    single.close()


def test_spaces_are_the_parallel_envs():
    single = SingleAgentEnv("evader")
    game = parallel_env()
    assert single.observation_space == game.observation_space("evader")
    assert single.action_space == game.action_space("evader")


def test_timeout_is_truncation_and_reward_is_the_learners():
    single = SingleAgentEnv("evader", stand_still, max_cycles=20)
    single.reset(options=SAFE_START)
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, truncated, info = single.step(np.zeros(2, np.float32))
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert (steps, terminated, truncated) == (20, False, True)
    assert info["outcome"] == "timeout"
    assert total == pytest.approx(-20 * 0.05)  # the evader's reward: minus the tracking time


def test_escape_is_termination():
    single = SingleAgentEnv("evader", stand_still)
    single.reset(options={"pursuer": (4.0, -1.0), "evader": (-2.0, 1.0)})
    while True:
        _, reward, terminated, truncated, info = single.step(np.array([0.0, -1.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["outcome"] == "escaped"
    assert reward == 0.0


def test_opponent_reset_before_its_first_action_every_episode():
    recorder = Recorder()
    single = SingleAgentEnv("pursuer", recorder, max_cycles=3)
    for _ in range(2):
        single.reset(options=SAFE_START)
        for _ in range(3):
            single.step(np.zeros(2, np.float32))
    assert recorder.calls == ["reset", "act", "act", "act"] * 2


def test_callable_and_act_opponents_play_the_same():
    config = GameConfig(corner_angle=1.2)
    scripted = StarSeekingPursuer(config)
    by_object = SingleAgentEnv("evader", scripted, config=config)
    by_callable = SingleAgentEnv("evader", scripted.act, config=config)
    for single in (by_object, by_callable):
        single.reset(seed=4)
    for _ in range(30):
        first = by_object.step(np.array([0.3, 0.3], np.float32))
        second = by_callable.step(np.array([0.3, 0.3], np.float32))
        assert first[4] == second[4]
        if first[2] or first[3]:
            break


def test_default_opponent_is_built_for_the_game():
    single = SingleAgentEnv("pursuer", corner_angle=2.0)
    assert isinstance(single.opponent, CornerRushEvader)
    assert single.opponent.config == single.config
    assert isinstance(SingleAgentEnv("evader").opponent, StarSeekingPursuer)


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        (("referee",), {}, "role"),
        (("pursuer", 3), {}, "opponent"),
        (("pursuer",), {"config": GameConfig(), "corner_angle": 1.0}, "not both"),
        (("pursuer",), {"config": {"corner_angle": 1.0}}, "GameConfig"),
        (("pursuer",), {"evader_speed": 0.0}, "evader_speed"),
        (("evader",), {"starts": "winnable"}, r"starts must be 'env' or a start sampler"),
        (("evader",), {"starts": 3}, r"starts must be 'env' or a start sampler"),
        (
            ("evader",),
            {"starts": BatchedWinnableStarts(GameConfig(), 2)},
            r"a sampler of N games' starts, for the vector envs",
        ),
    ],
)
def test_bad_arguments(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        SingleAgentEnv(*args, **kwargs)


def test_step_before_reset_is_an_error():
    with pytest.raises(ValueError, match="reset"):
        SingleAgentEnv("pursuer").step(np.zeros(2, np.float32))


def test_pickles_with_default_and_picklable_opponents():
    for single in (
        SingleAgentEnv("pursuer", config=GameConfig(corner_angle=0.9)),
        SingleAgentEnv("evader", stand_still, evader_speed=1.1),
    ):
        copy = pickle.loads(pickle.dumps(single))
        assert copy.config == single.config
        assert copy.role == single.role
        assert copy.reset(seed=3)[1] == single.reset(seed=3)[1]


def test_scripted_pursuer_reaches_the_star_region_against_a_still_evader():
    single = SingleAgentEnv("evader", max_cycles=200)
    single.reset(options={"pursuer": (3.0, -4.0), "evader": (-2.0, 4.0)})
    while True:
        *_, terminated, truncated, info = single.step(np.zeros(2, np.float32))
        if terminated or truncated:
            break
    assert info["outcome"] == "pursuer_in_star"
    # At full speed towards S*, 4 units up, on a path bent a little by the aim past its edge.
    assert 4.0 <= info["time"] <= 4.3


@pytest.mark.parametrize(
    "pursuer", [(4.0, -0.5), (-0.5, 4.0)], ids=["below-obstacle", "left-of-obstacle"]
)
def test_scripted_evader_escapes_a_still_pursuer(pursuer):
    single = SingleAgentEnv("pursuer", max_cycles=200)
    evader = (-1.0, 1.0) if pursuer[1] < 0 else (1.0, -1.0)
    single.reset(options={"pursuer": pursuer, "evader": evader})
    while True:
        *_, terminated, truncated, info = single.step(np.zeros(2, np.float32))
        if terminated or truncated:
            break
    assert info["outcome"] == "escaped"


def test_pickles_mid_episode_with_a_lambda_opponent():
    """Regression: a lambda opponent could not be pickled (SubprocVecEnv users hit it), and a
    copy lost the episode."""
    turn = np.array([0.3, -0.8], dtype=np.float32)
    single = SingleAgentEnv("pursuer", lambda observation: turn, corner_angle=1.4)
    single.reset(seed=5)
    for _ in range(3):
        single.step(np.array([0.0, 1.0], np.float32))
    twin = pickle.loads(pickle.dumps(single))
    assert twin.game.state().tobytes() == single.game.state().tobytes()
    for _ in range(10):
        mine, theirs = single.step([0.5, 0.5]), twin.step([0.5, 0.5])
        assert mine[0].tobytes() == theirs[0].tobytes()
        assert mine[1:] == theirs[1:]


def test_made_view_survives_a_refused_first_reset():
    """Regression: through gymnasium.make, a first reset() that raised left the env unusable
    (Gymnasium's passive checker: TypeError at the next step)."""
    single = gymnasium.make("corner_env/CornerTrackingPursuer-v1")
    with pytest.raises(ValueError, match="in the obstacle"):
        single.reset(seed=0, options={"pursuer": (-2.0, -2.0)})
    single.reset(seed=0, options=SAFE_START)
    *_, info = single.step(np.zeros(2, np.float32))
    assert info["time"] == pytest.approx(0.05)


def test_make_with_a_render_mode_that_is_no_string_names_the_allowed_ones():
    """Regression: gymnasium.make(..., render_mode=1) raised AttributeError inside Gymnasium."""
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['human'"):
        gymnasium.make("corner_env/CornerTrackingEvader-v1", render_mode=1)


def drawn_starts(role: str, starts: str | StartSampler, seed: int, n: int) -> np.ndarray:
    """The (pursuer, evader) starts of n episodes of the made view after reset(seed=seed)."""
    view = gymnasium.make(f"corner_env/CornerTracking{role.capitalize()}-v1", starts=starts)
    drawn = []
    for episode in range(n):
        _, info = view.reset(seed=seed if episode == 0 else None)
        drawn.append((info["pursuer_position"], info["evader_position"]))
    return np.array(drawn)


def values_of(starts: np.ndarray, config: GameConfig):
    return game_values(
        starts[:, 0],
        starts[:, 1],
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_winnable_starts_are_won_by_the_learner_per_the_games_value(role):
    config = GameConfig()
    env_values = values_of(drawn_starts(role, "env", seed=3, n=24), config)
    values = values_of(drawn_starts(role, WinnableStarts(role), seed=3, n=24), config)
    if role == "pursuer":
        assert (values.terminal == "star").all()
    else:
        # The evader's by the training scripts' rule: won at the bar or the corner, with t_f* of
        # at least MIN_VALUE and below the horizon (its margin: `winnable`'s own tests).
        assert np.isin(values.terminal, ["bar", "corner"]).all()
        assert (values.tracking_time >= MIN_VALUE).all()
        assert (values.tracking_time < config.horizon).all()
    # The default starts are not so chosen: the evader loses most of them, the pursuer some.
    default = env_values.pursuer_wins
    assert (~default if role == "pursuer" else default).any()


def test_the_views_winnable_starts_are_the_training_scripts_draws_from_its_generator():
    """One rule for both: the view's k-th start after reset(seed=s) is the k-th
    `draw_winnable_start` of a generator seeded s, which training draws its starts with."""
    config = GameConfig(corner_angle=1.3)
    rule = WinnableRule(("bar",), 0, 0.5)
    view = SingleAgentEnv("evader", config=config, starts=WinnableStarts("evader", rule))
    rng = np.random.default_rng(11)
    seen = set()
    for episode in range(3):
        _, info = view.reset(seed=11 if episode == 0 else None)
        pursuer, evader, _ = draw_winnable_start(rng, config, rule)
        assert (info["pursuer_position"], info["evader_position"]) == (pursuer, evader)
        seen.add((pursuer, evader))
    assert len(seen) == 3


def test_winnable_starts_are_reproducible_and_given_starts_are_kept():
    starts = WinnableStarts("evader")
    first = drawn_starts("evader", starts, seed=5, n=4)
    assert np.array_equal(first, drawn_starts("evader", starts, seed=5, n=4))
    assert not np.array_equal(first, drawn_starts("evader", starts, seed=6, n=4))
    assert len({tuple(start.ravel()) for start in first}) == 4  # each episode a new start
    view = gymnasium.make("corner_env/CornerTrackingEvader-v1", starts=starts)
    _, info = view.reset(seed=0, options=SAFE_START)
    assert info["pursuer_position"] == SAFE_START["pursuer"]
    assert info["evader_position"] == SAFE_START["evader"]


def test_a_view_with_a_start_sampler_survives_a_pickle():
    """Vector envs in subprocesses pickle their envs: the sampler travels with the view."""
    view = SingleAgentEnv("pursuer", starts=WinnableStarts("pursuer"))
    view.reset(seed=2)
    copy = pickle.loads(pickle.dumps(view))
    assert isinstance(copy.starts, WinnableStarts) and copy.starts.role == "pursuer"
    assert np.array_equal(copy.reset(seed=9)[0], view.reset(seed=9)[0])
    # The copy goes on drawing from the generator it was pickled with, as the original does.
    assert np.array_equal(copy.reset()[0], view.reset()[0])


class Blocked:
    """A start sampler whose every start is in the obstacle."""

    def draw_start(self, rng: np.random.Generator, config: GameConfig) -> tuple:
        return (-2.0, -2.0), (-1.0, 4.0)


def test_a_sampler_whose_starts_the_env_refuses_is_named_in_the_error():
    view = SingleAgentEnv("evader", starts=Blocked())
    with pytest.raises(ValueError, match=f"refused {START_REDRAWS} starts of <.*Blocked"):
        view.reset(seed=0)
    _, info = view.reset(seed=0, options=SAFE_START)  # the view is still usable
    assert info["evader_position"] == SAFE_START["evader"]


def test_winnable_starts_take_the_evaders_rule_only():
    with pytest.raises(ValueError, match="rule is the rule of the evader's wins"):
        WinnableStarts("pursuer", WinnableRule())
    with pytest.raises(ValueError, match="role"):
        WinnableStarts("referee")  # type: ignore[arg-type]
    assert WinnableStarts("evader").rule == WinnableRule()


def test_the_start_samplers_module_example_runs():
    assert doctest.testmod(starts_module).failed == 0
