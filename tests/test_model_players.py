"""`training.load_player`: every shipped model plays its suite's game in the parallel env and as
the opponent of the single-agent view, the drawn-games ones fed the game's parameters; a model of
the other role is refused; nothing in a model file is unpickled.

Each action is compared with one computed here from the network itself (SB3's `predict` on the
observation built by hand: the canonical frame, the game's parameters, the heading), and the
drawn-games models are played at a corner angle far from the default one, where the parameters
they are fed change what they do.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from test_model_loading import serialized, tampered_weights, with_entry

import training
from corner_env import (
    CornerRushEvader,
    GameConfig,
    SingleAgentEnv,
    StarSeekingPursuer,
    other_role,
    parallel_env,
)
from corner_env.geometry import reflect_across_bisector
from corner_env.single_agent import Actor
from training.evaluation.score_cards import SuiteStart, read_suite
from training.layers.wrappers import to_canonical
from training.players.model_players import GameSeeingPlayer, ModelPlayer
from training.players.registry import make_player
from training.sb3.model_files import load_model, model_metadata, read_model_data

MODELS = Path(__file__).resolve().parents[1] / "models"
SHIPPED = sorted(MODELS.glob("*.zip"))
DRAWN_GAMES = [p for p in SHIPPED if model_metadata(read_model_data(p))["game_parameters"]]
STEPS = 12


def role_of(path: Path) -> str:
    return json.loads(path.with_suffix(".json").read_text())["role"]


def suite_start(path: Path) -> SuiteStart:
    """A start of the model's first suite, in the game furthest from the default corner angle."""
    suite = read_suite(json.loads(path.with_suffix(".json").read_text())["suites"][0])
    default = GameConfig().corner_angle
    return max(suite.starts, key=lambda s: abs(s.config.corner_angle - default))


def scripted_opponent(role: str, config: GameConfig):
    """The scripted player of `role`: cheap, no planner."""
    return StarSeekingPursuer(config) if role == "pursuer" else CornerRushEvader(config)


def network_action(model, meta: dict, observation: np.ndarray, config: GameConfig) -> np.ndarray:
    """The model's action worked out here: the observation brought to the canonical frame where
    it was trained there, the game's (cos, sin of the corner angle, v_e / v_p) after it where it
    saw them, its deterministic action, scaled to unit length (heading), reflected back."""
    seen, mirrored = np.asarray(observation, np.float32), False
    if meta["canonical_frame"]:
        seen, mirrored = to_canonical(seen, config.corner_angle)
    if meta["game_parameters"]:
        angle, ratio = config.corner_angle, config.evader_speed / config.pursuer_speed
        seen = np.concatenate([seen, np.float32([math.cos(angle), math.sin(angle), ratio])])
    action, _ = model.predict(seen.astype(np.float32), deterministic=True)
    action = np.asarray(action, np.float32)
    assert meta["heading_actions"]  # every shipped model acts by headings
    action = action / np.float32(np.hypot(action[0], action[1]))
    return reflect_across_bisector(action, config.corner_angle) if mirrored else action


@pytest.fixture(scope="module", params=SHIPPED, ids=lambda p: p.stem)
def shipped(request: pytest.FixtureRequest) -> Path:
    return request.param


def test_every_shipped_model_plays_its_suites_game_in_the_parallel_env(shipped: Path) -> None:
    role, start = role_of(shipped), suite_start(shipped)
    config = start.config
    meta = model_metadata(read_model_data(shipped))
    model = load_model(shipped)
    player = training.load_player(shipped, role, config)
    assert isinstance(player, Actor)
    opponent = scripted_opponent(other_role(role), config)
    env = parallel_env(**asdict(config))
    observations, _ = env.reset(options={"pursuer": start.pursuer, "evader": start.evader})
    player.reset()
    played = 0
    while env.agents and played < STEPS:
        action = player.act(observations[role])
        expected = network_action(model, meta, observations[role], config)
        np.testing.assert_allclose(action, expected, atol=1e-6)
        actions = {role: action, other_role(role): opponent.act(observations[other_role(role)])}
        observations, *_ = env.step(actions)
        played += 1
    assert played >= 2


@pytest.mark.parametrize("shipped", DRAWN_GAMES, ids=lambda p: p.stem)
def test_a_drawn_games_model_is_fed_the_games_own_parameters(shipped: Path) -> None:
    role, start = role_of(shipped), suite_start(shipped)
    config = start.config
    assert abs(config.corner_angle - GameConfig().corner_angle) > 0.5
    player = training.load_player(shipped, role, config)
    # The same network and frame, handed the default game's parameters instead of this game's.
    blind = GameSeeingPlayer(ModelPlayer(shipped, role, config.corner_angle), GameConfig())
    env = parallel_env(**asdict(config))
    observations, _ = env.reset(options={"pursuer": start.pursuer, "evader": start.evader})
    opponent = scripted_opponent(other_role(role), config)
    differ = 0
    for _ in range(STEPS):
        if not env.agents:
            break
        action = player.act(observations[role])
        differ += int(not np.allclose(action, blind.act(observations[role]), atol=1e-3))
        actions = {role: action, other_role(role): opponent.act(observations[other_role(role)])}
        observations, *_ = env.step(actions)
    assert differ > 0  # a loader that forgot the parameters would fail here


def test_a_loaded_model_is_the_opponent_of_the_single_agent_view(shipped: Path) -> None:
    # The view's episode, its learner standing still, is the parallel env's with the model
    # played by hand against a standing player.
    role, start = role_of(shipped), suite_start(shipped)
    config, learner = start.config, other_role(role)
    options = {"pursuer": start.pursuer, "evader": start.evader}
    view = SingleAgentEnv(learner, training.load_player(shipped, role, config), config=config)
    seen, _ = view.reset(options=options)
    player = training.load_player(shipped, role, config)
    env = parallel_env(**asdict(config))
    observations, _ = env.reset(options=options)
    still = np.zeros(2, np.float32)
    for _ in range(STEPS):
        np.testing.assert_array_equal(seen, observations[learner])
        seen, _, terminated, truncated, _ = view.step(still)
        observations, *_ = env.step({role: player.act(observations[role]), learner: still})
        if terminated or truncated:
            assert not env.agents
            break


def test_both_roles_have_a_drawn_games_model() -> None:
    assert sorted(role_of(p) for p in DRAWN_GAMES) == ["evader", "pursuer"]


def test_a_model_of_the_other_role_is_refused_naming_both(shipped: Path) -> None:
    role = role_of(shipped)
    wrong = other_role(role)
    with pytest.raises(ValueError, match=f"trained as the {role}, not as the {wrong}"):
        training.load_player(shipped, wrong, GameConfig())
    with pytest.raises(ValueError, match="role must be 'pursuer' or 'evader', got 'bar'"):
        training.load_player(shipped, "bar", GameConfig())  # type: ignore[arg-type]


def test_a_drawn_games_model_fed_the_envs_observation_alone_says_what_is_missing() -> None:
    # The registry's player of a saved model takes the observation as it comes: a drawn-games
    # model there gets a clear error naming the loader, not SB3's shape check.
    config = GameConfig(corner_angle=1.0)
    player = make_player(str(MODELS / "evader_games.zip"), "evader", config)
    observations, _ = parallel_env(**asdict(config)).reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(13,\), got \(10,\).*training.load_player"):
        player.act(observations["evader"])


def test_a_pickle_planted_in_a_shipped_model_never_runs(shipped: Path, tmp_path: Path) -> None:
    role, config = role_of(shipped), suite_start(shipped).config
    marker = tmp_path / "PWNED"
    # An entry the safe loader rebuilds: the model plays, the pickle beside it is never opened.
    rebuilt = with_entry(shipped, tmp_path / "rebuilt.zip", "lr_schedule", serialized(marker))
    observation = parallel_env(**asdict(config)).reset(seed=0)[0][role]
    played = training.load_player(rebuilt, role, config).act(observation)
    np.testing.assert_array_equal(
        played, training.load_player(shipped, role, config).act(observation)
    )
    # An entry only unpickling could restore, and weights that are a pickle: refused by name.
    surprise = with_entry(shipped, tmp_path / "surprise.zip", "surprise", serialized(marker))
    with pytest.raises(ValueError, match=r"'surprise'.*refused"):
        training.load_player(surprise, role, config)
    weights = tampered_weights(shipped, tmp_path / "weights.zip", marker)
    with pytest.raises(ValueError, match="weights-only loader refused"):
        training.load_player(weights, role, config)
    assert not marker.exists()
