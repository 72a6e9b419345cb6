"""Games drawn per episode and the observation that names them
(`training.layers.game_randomisation`): the drawn games, their starts and opponents, seeding, the
saved option, and a model trained on drawn games playing the `angles` suite through the score-card
tool, checked against a replay that builds the model's observation on its own."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from corner_env import GameConfig, raw_env
from policies import DominantPursuer, plan_pursuit
from policies import starts as starts_module
from policies.starts import WinnableRule, winnable
from training import train_evader
from training.args import CurriculumArgs, GameArgs, RunArgs
from training.evaluation import evaluate, score_cards
from training.evaluation.evaluate import play_episode
from training.evaluation.score_cards import read_suite
from training.layers import game_randomisation
from training.layers.game_randomisation import DrawnGameStarts, GameDraw
from training.layers.vec_envs import make_vec_env
from training.players.model_players import seeing_game
from training.players.registry import make_player
from training.sb3.model_files import load_model, model_metadata, read_model_data

ANGLES = (0.5, 2.5)  # the `angles` suite's range
SPEEDS = (0.3, 1.3)  # the `speeds` suite's
BOTH = GameDraw(corner_angle=ANGLES, evader_speed=SPEEDS)


def parameters_of(config: GameConfig) -> list[float]:
    """What the observation must carry after the env's 10 numbers, computed here on its own."""
    a = config.corner_angle
    return np.float32(
        [math.cos(a), math.sin(a), config.evader_speed / config.pursuer_speed]
    ).tolist()


def drawn_envs(seed: int, n_envs: int = 2, draw: GameDraw = BOTH, vec_env: str = "pymunk"):
    return make_vec_env(
        "evader", ["analytic"], GameArgs(), n_envs=n_envs, seed=seed, heading_actions=True,
        game_draw=draw, vec_env=vec_env,
    )  # fmt: skip


def play(venv, steps: int, seed: int) -> tuple[list[np.ndarray], list[tuple[GameConfig, ...]]]:
    """Headings for the corner, a little off at random (the games end by escapes, whose steps
    vary), for `steps`; the observations, and each game's game after every step."""
    rng = np.random.default_rng(seed)
    observations = [venv.reset()]
    games = [venv.unwrapped.games.configs]
    for _ in range(steps):
        noise = rng.uniform(-0.3, 0.3, (venv.num_envs, 2))
        actions = (noise - observations[-1][:, 2:4]).astype(np.float32)
        observation, _, _, _ = venv.step(actions)
        observations.append(observation)
        games.append(venv.unwrapped.games.configs)
    return observations, games


@pytest.mark.parametrize("vec_env", ["pymunk", "batched"])
def test_every_episode_plays_a_drawn_game_its_observation_names_and_its_rule_starts(
    vec_env: str,
) -> None:
    venv = drawn_envs(5, n_envs=2, vec_env=vec_env)
    batch, opponents = venv.unwrapped.games, venv.unwrapped.vector.opponent
    rule = WinnableRule()
    rng = np.random.default_rng(0)
    observations = venv.reset()
    games: list[GameConfig] = []
    started = [True, True]
    while len(games) < 8:
        for g in np.flatnonzero(started):
            game = batch.configs[g]
            games.append(game)
            assert ANGLES[0] <= game.corner_angle <= ANGLES[1]
            assert SPEEDS[0] <= game.evader_speed <= SPEEDS[1]
            assert asdict(game) == {**asdict(GameConfig()), **{
                "corner_angle": game.corner_angle, "evader_speed": game.evader_speed,
            }}  # fmt: skip
            # The start is winnable in this episode's own game, by the default rule.
            pursuer = batch.pursuer_start[g : g + 1]
            assert winnable(pursuer, tuple(batch.evader_start[g]), game, rule)[0][0], game
            # The analytic pursuer plans in it.
            assert opponents.pools[g].players[0].config == game
        for g in range(2):
            # The observation: this game's own 10 numbers, then its parameters.
            assert observations[g, :10].tolist() == batch.observations()[g].tolist()
            assert observations[g, 10:].tolist() == parameters_of(batch.configs[g])
        playing = batch.configs
        actions = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        observations, _, started, infos = venv.step(actions)
        for g in np.flatnonzero(started):  # the last observation names the game it ended in
            assert infos[g]["terminal_observation"][10:].tolist() == parameters_of(playing[g])
    assert len(set(games)) == len(games)
    assert max(g.corner_angle for g in games) - min(g.corner_angle for g in games) > 0.5


def test_the_same_seed_draws_the_same_games_bit_for_bit() -> None:
    first, games_first = play(drawn_envs(seed=11), 300, seed=1)
    again, games_again = play(drawn_envs(seed=11), 300, seed=1)
    _, games_other = play(drawn_envs(seed=12), 300, seed=1)
    assert games_first == games_again
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert games_first[0] != games_other[0]
    assert len({g for step in games_first for g in step}) > 2  # games change at resets


def test_draws_are_uniform_over_the_ranges_and_keep_the_rest_of_the_game() -> None:
    rng = np.random.default_rng(3)
    base = GameArgs(dt=0.1, pursuer_speed=2.0)
    drawn = [BOTH.draw(rng, base) for _ in range(2000)]
    assert all(type(g) is GameArgs for g in drawn)  # the start rule travels with the game
    assert {(g.dt, g.pursuer_speed, g.winnable_starts) for g in drawn} == {(0.1, 2.0, True)}
    for name, (low, high) in (("corner_angle", ANGLES), ("evader_speed", SPEEDS)):
        values = np.array([getattr(g, name) for g in drawn])
        assert stats.kstest(values, stats.uniform(low, high - low).cdf).pvalue > 1e-3, name
    only_angles = GameDraw(corner_angle=ANGLES).draw(rng, base)
    assert only_angles.evader_speed == base.evader_speed


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"corner_angle": (2.5, 0.5)}, r"corner_angle_range .* low > high"),
        ({"corner_angle": (0.0, 1.0)}, r"corner_angle_range .*corner_angle must lie in \(0, pi\)"),
        ({"evader_speed": (0.3, 1e7)}, r"evader_speed_range .*evader_speed must be a positive"),
        ({"evader_speed": "ab"}, r"evader_speed_range must be a pair \(low, high\)"),
        ({"corner_angle": (1.0,)}, r"corner_angle_range must be a pair"),
        ({}, r"needs corner_angle_range or evader_speed_range"),
    ],
)
def test_bad_ranges_are_refused_by_name(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GameDraw(**kwargs)


def test_run_args_validate_the_ranges() -> None:
    with pytest.raises(ValueError, match="corner_angle_range"):
        RunArgs(curriculum=CurriculumArgs(corner_angle_range=(1.0, 4.0))).validate("evader")
    assert CurriculumArgs().game_draw() is None
    assert CurriculumArgs(evader_speed_range=SPEEDS).game_draw() == GameDraw(evader_speed=SPEEDS)


@pytest.fixture(scope="module")
def drawn_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An evader trained 256 steps on drawn angles and speeds, through the real CLI, on the
    batched engine."""
    tmp = tmp_path_factory.mktemp("drawn")
    result = train_evader.main([
        "--vec-env", "batched", "--n-envs", "2", "--n-steps", "128", "--batch-size", "64",
        "--n-epochs", "2",
        "--total-timesteps", "256", "--eval-every", "256", "--eval-episodes", "2",
        "--no-progress-bar", "--runs-dir", str(tmp / "runs"),
        "--corner-angle-range", *map(str, ANGLES), "--evader-speed-range", *map(str, SPEEDS),
    ])  # fmt: skip
    return result.model_path


def manual_action(model, observation: np.ndarray, config: GameConfig) -> np.ndarray:
    """The drawn model's heading, its observation built here: the 10 numbers and the game's."""
    seen = np.concatenate([observation, np.float32(parameters_of(config))]).astype(np.float32)
    action, _ = model.predict(seen, deterministic=True)
    action = np.asarray(action, np.float32)
    return action / np.float32(np.hypot(action[0], action[1]))


class ManualEvader:
    def __init__(self, model, config: GameConfig) -> None:
        self.model, self.config = model, config

    def act(self, observation: np.ndarray) -> np.ndarray:
        return manual_action(self.model, observation, self.config)


def test_a_drawn_model_saves_the_option_and_loads_with_its_observation(drawn_model) -> None:
    meta = model_metadata(read_model_data(drawn_model))
    assert meta["game_parameters"] is True and meta["heading_actions"] is True
    model = load_model(drawn_model)
    assert model.observation_space.shape == (13,)
    assert (run := drawn_model.parent / "eval.csv").is_file() and len(run.read_text().split()) == 2


class Recording:
    """A player that keeps every observation it is handed (the spy of the next test)."""

    def __init__(self, player) -> None:
        self.player, self.seen = player, []

    def reset(self) -> None:
        getattr(self.player, "reset", lambda: None)()

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.seen.append(np.array(observation))
        return self.player.act(observation)


def test_the_score_card_tool_feeds_a_drawn_model_each_starts_game(
    drawn_model, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = str(drawn_model)
    made: dict[GameConfig, Recording] = {}

    def recorded(name: str, role: str, config: GameConfig, seed: int = 0):
        player = make_player(name, role, config, seed)
        if name != spec:
            return player
        made[config] = Recording(player)
        return made[config]

    monkeypatch.setattr(score_cards, "make_player", recorded)
    out = tmp_path / "card.json"
    score_cards.main(["--evader", spec, "--suite", "angles", "--first", "3", "--json", str(out)])
    # What the model's player was handed, in each start's game: that game's parameters.
    suite = read_suite("angles", first=3)
    assert sorted(made, key=str) == sorted({s.config for s in suite.starts}, key=str)
    for config, player in made.items():
        assert player.seen and {tuple(o[10:].tolist()) for o in player.seen} == {
            tuple(parameters_of(config))
        }
    card = json.loads(out.read_text())[0]
    assert len({s.config.corner_angle for s in suite.starts}) == 3
    model = load_model(drawn_model)
    sensitive = 0
    for k, start in enumerate(suite.starts):
        config = start.config
        game = raw_env(**asdict(config))
        # The score-card tool's player acts as the model on the observation built here, exactly.
        player = seeing_game(make_player(spec, "evader", config), spec, config)
        observations, _ = game.reset(options={"pursuer": start.pursuer, "evader": start.evader})
        ours = player.act(observations["evader"])
        assert ours.tolist() == manual_action(model, observations["evader"], config).tolist()
        base = manual_action(model, observations["evader"], GameConfig())
        sensitive += int(base.tolist() != ours.tolist())
        # And the card's episode is the replay's, against the open-loop analytic pursuer.
        replay = play_episode(
            game, DominantPursuer(config), ManualEvader(model, config),
            (start.pursuer, start.evader),
        )  # fmt: skip
        episode = card["episodes"]["analytic"][k]
        assert (episode["outcome"], episode["tracking_time"]) == (
            replay.outcome,
            replay.tracking_time,
        )
        assert episode["tf_star"] == pytest.approx(
            plan_pursuit(start.pursuer, start.evader, corner_angle=config.corner_angle,
                         pursuer_speed=config.pursuer_speed,
                         evader_speed=config.evader_speed).tracking_time
        )  # fmt: skip
    assert sensitive == 3  # the model's action depends on the parameters: this test could fail


def test_the_evaluation_feeds_a_drawn_model_its_games_parameters(
    drawn_model, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = str(drawn_model)
    made: list[Recording] = []

    def recorded(name: str, role: str, config: GameConfig, seed: int = 0):
        player = make_player(name, role, config, seed)
        if name == spec:
            made.append(Recording(player))
            return made[-1]
        return player

    monkeypatch.setattr(evaluate, "make_player", recorded)
    report = evaluate.main(
        ["--evader", spec, "--episodes", "2", "--corner-angle", "1.0", "--evader-speed", "0.8"]
    )
    assert len(report["episodes"][spec]) == 2 and len(made) == 1
    game = GameConfig(corner_angle=1.0, evader_speed=0.8)
    assert {tuple(o[10:].tolist()) for o in made[0].seen} == {tuple(parameters_of(game))}


def test_models_without_the_option_play_the_ten_numbers(tmp_path: Path) -> None:
    result = train_evader.main([
        "--vec-env", "dummy", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64",
        "--n-epochs", "1",
        "--total-timesteps", "128", "--eval-every", "0", "--no-progress-bar",
        "--no-value-shaping", "--runs-dir", str(tmp_path / "runs"),
    ])  # fmt: skip
    spec = str(result.model_path)
    assert model_metadata(read_model_data(spec))["game_parameters"] is False
    player = make_player(spec, "evader", GameConfig())
    assert seeing_game(player, spec, GameConfig()) is player
    assert load_model(spec).observation_space.shape == (10,)


def test_resume_and_pools_refuse_what_they_cannot_feed(drawn_model, capsys) -> None:
    with pytest.raises(SystemExit):
        train_evader.main(["--resume", str(drawn_model), "--total-timesteps", "512",
                           "--no-progress-bar"])  # fmt: skip
    assert "trained with the game's parameters" in capsys.readouterr().err
    with pytest.raises(ValueError, match="opponent pools do not feed it"):
        make_vec_env("pursuer", [str(drawn_model)], GameArgs(), n_envs=2, seed=0, game_draw=BOTH)


def test_the_drawn_games_sampler_reseeds_per_game_and_a_failed_draw_changes_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    base, rule = GameConfig(), WinnableRule()
    sampler = DrawnGameStarts(BOTH, base, 3, rule, seed=4)
    starts = sampler.draw(np.arange(3))
    configs = sampler.configs(np.arange(3))
    # Game g draws as a one-game sampler seeded 4 + g does, in the game it draws.
    for g in range(3):
        alone = DrawnGameStarts(BOTH, base, 1, rule, seed=4 + g)
        pursuer, _ = alone.draw(np.array([0]))
        assert alone.configs(np.array([0])) == [configs[g]]
        assert np.array_equal(pursuer[0], starts[0][g])
        assert winnable(pursuer, tuple(starts[1][g]), configs[g], rule)[0][0]
    assert len(set(configs)) == 3
    # No game with a start by the rule: refused by name, the sampler as it was.
    monkeypatch.setattr(game_randomisation, "MAX_GAME_DRAWS", 2)
    strict = DrawnGameStarts(BOTH, GameConfig(max_cycles=20), 2, WinnableRule(min_value=1.99))
    monkeypatch.setattr(starts_module, "MAX_START_BATCHES", 1)
    states = [rng.bit_generator.state for rng in strict._rngs]
    with pytest.raises(ValueError, match="with a start by the start rule in 2 draws"):
        strict.draw(np.arange(2))
    assert [rng.bit_generator.state for rng in strict._rngs] == states
    assert strict.configs(np.arange(2)) == [GameConfig(max_cycles=20)] * 2
    # Without a rule the games are drawn and the starts left to the game batch.
    assert DrawnGameStarts(BOTH, base, 2, None, seed=0).draw(np.arange(2)) == (None, None)
