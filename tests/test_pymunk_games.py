"""`PymunkGames`, the pymunk env behind the batched engine's interface, against `BatchedGame`:
the same starts and actions give the same games step for step (positions bit for bit,
observations, rewards, flags, outcomes), per-game configs included; and against the pymunk env
itself for the starts it draws, its refusals and its seeding."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from corner_env import GameConfig, parallel_env
from corner_env.batched import BatchedGame
from corner_env.pymunk_games import ProcessPymunkGames, PymunkGames

SEEN = [((3.0, -4.0), (2.0, 3.0)), ((4.0, -1.0), (3.0, 2.0)), ((2.0, -5.0), (4.0, 4.0))]
BLOCKED = ((1.0, -3.0), (-3.0, 1.0))  # the obstacle (third quadrant at pi/2) between them


def drawn_game(base: GameConfig, rng: np.random.Generator) -> GameConfig:
    return replace(
        base,
        corner_angle=float(rng.uniform(0.3, 2.8)),
        evader_speed=float(base.evader_speed * rng.uniform(0.5, 1.5)),
    )


@pytest.mark.parametrize("per_game", [False, True])
def test_both_batches_play_the_same_games_from_the_same_starts(per_game: bool) -> None:
    """Restarts take the engine's drawn starts (and, per game, a newly drawn game)."""
    config, n = GameConfig(corner_angle=1.3, max_cycles=40), 12
    engine, pymunk = BatchedGame(n, config, seed=4), PymunkGames(n, config, seed=4)
    draws, rng = np.random.default_rng(7), np.random.default_rng(8)

    def restart(index: np.ndarray) -> None:
        configs = [drawn_game(config, draws) for _ in index] if per_game else None
        engine.reset(index, configs=configs)
        pymunk.reset(index, pursuer=engine.pursuer[index], evader=engine.evader[index],
                     configs=configs)  # fmt: skip

    restart(np.arange(n))
    ended = exact = 0
    for _ in range(150):
        index = np.flatnonzero(~engine.running)
        assert index.tolist() == np.flatnonzero(~pymunk.running).tolist()
        if index.size:
            ended += index.size
            restart(index)
        assert pymunk.configs == engine.configs
        actions = rng.uniform(-2.0, 2.0, (2, n, 2))
        ours, theirs = pymunk.step(*actions), engine.step(*actions)
        assert np.array_equal(pymunk.pursuer, engine.pursuer)
        assert np.array_equal(pymunk.evader, engine.evader)
        exact += int(np.array_equal(ours.observations, theirs.observations))
        np.testing.assert_allclose(ours.observations, theirs.observations, rtol=0, atol=1e-6)
        for name in ("rewards", "terminated", "truncated"):
            assert np.array_equal(getattr(ours, name), getattr(theirs, name)), name
        for name in ("steps", "los", "outcome", "pursuer_start", "evader_start"):
            assert np.array_equal(getattr(pymunk, name), getattr(engine, name)), name
        assert pymunk.infos() == engine.infos()
    assert ended >= n and exact >= 140


def test_each_game_draws_its_starts_as_its_env_seeded_seed_plus_g() -> None:
    config = GameConfig(corner_angle=1.1)
    games = PymunkGames(3, config, seed=5)
    games.reset()
    for g in range(3):
        info = parallel_env(corner_angle=1.1).reset(seed=5 + g)[1]["pursuer"]
        assert tuple(games.pursuer_start[g]) == info["pursuer_position"]
        assert tuple(games.evader_start[g]) == info["evader_position"]
    # Later resets go on from each env's generator; reset(seed=s) reseeds game g with s + g.
    again = games.reset([2, 0], seed=9)
    env = parallel_env(corner_angle=1.1)
    for g in (0, 2):
        assert np.array_equal(again[g], env.reset(seed=9 + g)[0]["pursuer"])
    before = games.observations()
    games.reset([1])
    assert not np.array_equal(before[1], games.observations()[1])
    assert np.array_equal(before[[0, 2]], games.observations()[[0, 2]])
    assert games.steps.tolist() == [0, 0, 0]


def test_a_refused_start_or_config_names_the_game_and_changes_nothing() -> None:
    games = PymunkGames(3, GameConfig(), seed=0)
    pursuers, evaders = [s[0] for s in SEEN], [s[1] for s in SEEN]
    games.reset(pursuer=pursuers, evader=evaders)
    games.step(np.ones((3, 2)), np.ones((3, 2)))
    before = (games.observations(), games.pursuer.copy(), games.steps.copy())
    with pytest.raises(ValueError, match=r"game 1: options: pursuer .* do not see each other"):
        games.reset(pursuer=[SEEN[0][0], BLOCKED[0], SEEN[2][0]],
                    evader=[SEEN[0][1], BLOCKED[1], SEEN[2][1]])  # fmt: skip
    with pytest.raises(ValueError, match=r"game 2: configs may differ .* only in"):
        games.reset([0, 2], configs=[GameConfig(), GameConfig(dt=0.2)])
    with pytest.raises(ValueError, match=r"pursuer starts must have shape \(2, 2\)"):
        games.reset([0, 1], pursuer=[SEEN[0][0]])
    with pytest.raises(ValueError, match=r"action for 'evader' in game 1 must be finite"):
        games.step(np.zeros((3, 2)), [[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]])
    after = (games.observations(), games.pursuer.copy(), games.steps.copy())
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    fresh = PymunkGames(1)
    with pytest.raises(ValueError, match="game 0 was never reset"):
        fresh.step(np.zeros((1, 2)), np.zeros((1, 2)))
    for bad in (0, True, 2.5):
        with pytest.raises(ValueError, match="n_games must be a whole number"):
            PymunkGames(bad)  # type: ignore[arg-type]


def test_in_worker_processes_the_games_are_one_batchs_and_refusals_change_nothing() -> None:
    config, n = GameConfig(corner_angle=1.2, max_cycles=30), 5
    ours = ProcessPymunkGames(n, config, seed=3, processes=2)
    try:
        one = PymunkGames(n, config, seed=3)
        draws, rng = np.random.default_rng(1), np.random.default_rng(2)
        assert np.array_equal(ours.reset(), one.reset())  # each env's own draws, seed + g
        for _ in range(80):
            index = np.flatnonzero(~one.running)
            if index.size:
                configs = [drawn_game(config, draws) for _ in index]
                one.reset(index, configs=configs)
                ours.reset(index, configs=configs)
            actions = rng.uniform(-2.0, 2.0, (2, n, 2))
            a, b = ours.step(*actions), one.step(*actions)
            assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
            assert ours.configs == one.configs
            for name in ("pursuer", "evader_start", "steps", "los", "outcome"):
                assert np.array_equal(getattr(ours, name), getattr(one, name)), name
        before = (ours.observations(), ours.configs, ours.steps.copy())
        # Game 4 (in the second worker) refuses its start: the first worker's reset is undone.
        starts = [SEEN[0], SEEN[1], SEEN[2], SEEN[0], BLOCKED]
        with pytest.raises(ValueError, match=r"^game 4: options: pursuer .* do not see"):
            ours.reset(pursuer=[p for p, _ in starts], evader=[e for _, e in starts])
        with pytest.raises(ValueError, match=r"action for 'pursuer' in game 3 must be finite"):
            ours.step([[0.0, 0.0]] * 3 + [[np.inf, 0.0], [0.0, 0.0]], np.zeros((n, 2)))
        after = (ours.observations(), ours.configs, ours.steps.copy())
        assert np.array_equal(before[0], after[0]) and before[1:2] == after[1:2]
        assert np.array_equal(before[2], after[2])
        ours.step(np.zeros((n, 2)), np.zeros((n, 2)))  # the workers play on
    finally:
        ours.close()
