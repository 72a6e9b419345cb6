"""Saved models and opponent pools in the batched engine, against their single-game players.

Models are real SB3 models trained for a few hundred steps (PPO and SAC, in the game's frame and
the canonical one, with heading actions and without), saved and loaded as the training scripts
do. Games are played in the batched engine (tested step for step against the pymunk env); at every
step the batched player's actions are compared with those of the single-game players
(`ModelPlayer`, `OpponentPool` of env g as `make_vec_env` builds it) on the same observations.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv

from corner_env import GameConfig, SingleAgentEnv, other_role
from corner_env.batched import BatchedGame
from corner_env.vector import PerGamePlayers
from corner_env.vector_sb3 import RoleVecEnv
from policies.batched_players import BatchedDominantPursuer
from training.layers.wrappers import CanonicalFrame, HeadingActions, to_canonical
from training.players.registry import (
    BatchedOpponentPool,
    BatchedPolicyPlayer,
    ModelPlayer,
    OpponentPool,
    batched_player,
    batched_pool,
    make_player,
)
from training.rllib.players import RLlibPlayer, weights_path

# A corner whose bisector is no axis of the arena's box, so that the reflection is no swap of
# coordinates; short episodes, so that games end and restart often.
CONFIG = GameConfig(corner_angle=1.2, max_cycles=40)
N_GAMES = 12
# The batched network's float32 arithmetic differs from one row's by a few float32 steps
# (`PolicyPlayer.actions`); a heading action divides that by the network's action's length
# (`tolerance`). Each decision the player makes moves an action by far more (the test of the
# canonical frame checks by how much).
ATOL = 1e-6

# name: (algorithm, role, canonical frame, heading actions)
MODELS = {
    "ppo_pursuer": ("ppo", "pursuer", False, False),
    "ppo_pursuer_canonical_heading": ("ppo", "pursuer", True, True),
    "ppo_evader_heading": ("ppo", "evader", False, True),
    "ppo_evader_canonical": ("ppo", "evader", True, False),
    "sac_evader_canonical_heading": ("sac", "evader", True, True),
}
OPPONENT = {"pursuer": "corner_rush", "evader": "star_seeking"}  # no planner: quick


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread() -> Iterator[None]:
    # These networks are tiny: on a loaded two-core machine a second thread made training and
    # per-row predicts several times slower.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Each of MODELS trained (`train`) and saved."""
    folder = tmp_path_factory.mktemp("models")
    paths = {}
    for name, spec in MODELS.items():
        paths[name] = folder / f"{name}.zip"
        train(*spec).save(paths[name])
    return paths


def train(algorithm: str, role: str, canonical: bool, heading: bool) -> PPO | SAC:
    """A model trained for a few hundred steps in these wrappers, as `training.sb3.loop` makes it
    (its `corner_tracking` attribute included)."""
    opponent = make_player(OPPONENT[role], other_role(role), CONFIG)
    env: gymnasium.Env = SingleAgentEnv(role, opponent, config=CONFIG)
    if canonical:
        env = CanonicalFrame(env)
    if heading:
        env = HeadingActions(env)
    if algorithm == "ppo":
        model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, seed=0, device="cpu")
        model.learn(256)
    else:
        model = SAC("MlpPolicy", env, learning_starts=64, seed=0, device="cpu")
        model.learn(128)
    model.corner_tracking = {
        "role": role,
        "algorithm": algorithm,
        "heading_actions": heading,
        "canonical_frame": canonical,
    }
    return model


def play(
    role: str,
    batched,
    singles,
    check,
    *,
    steps: int = 100,
    seed: int = 1,
) -> tuple[int, list[np.ndarray]]:
    """Play `batched` as `role` in N_GAMES games of the batched engine against random commands;
    at every step, `check(actions, observations)`. `singles[g]` (with `reset()`) is reset at each
    of game g's starts. Returns the number of starts and the observations seen."""
    games = BatchedGame(N_GAMES, CONFIG, seed=seed)
    observations = games.reset()
    batched.reset(np.arange(N_GAMES), observations)
    for single in singles:
        single.reset()
    rng = np.random.default_rng(seed + 1)
    starts, seen = N_GAMES, []
    for _ in range(steps):
        ended = np.flatnonzero(~games.running)
        if ended.size:
            observations = games.reset(ended)
            batched.reset(ended, observations)
            for game in ended:
                singles[game].reset()
            starts += ended.size
        actions = batched.act(observations)
        check(actions, observations)
        seen.append(observations)
        # The other role: random commands, often at full speed, so that games end both ways.
        other = rng.uniform(-1.0, 1.0, (N_GAMES, 2)) * rng.choice([1.0, 3.0], (N_GAMES, 1))
        pursuer, evader = (actions, other) if role == "pursuer" else (other, actions)
        observations = games.step(pursuer, evader).observations
    return starts, seen


def tolerance(
    single: ModelPlayer, observations: np.ndarray, heading: bool, rows: np.ndarray
) -> np.ndarray:
    """ATOL for the action of each of `rows` (the others get ATOL), divided for a heading action
    by the length of the network's action (the same in both frames: a reflection keeps it)."""
    out = np.full((len(observations), 1), ATOL)
    if heading:
        for g in rows:
            row = observations[g]
            canonical = to_canonical(row, CONFIG.corner_angle)[0]
            raw = single._model.predict(canonical, deterministic=True)[0]
            out[g] /= np.hypot(*raw)
    return out


@pytest.mark.parametrize("name", sorted(MODELS))
def test_a_saved_model_acts_in_every_game_as_its_model_player(models, name: str) -> None:
    _, role, canonical, heading = MODELS[name]
    batched = batched_player(str(models[name]), role, CONFIG, N_GAMES, seed=0)
    assert isinstance(batched, BatchedPolicyPlayer)
    single = ModelPlayer(models[name], role, CONFIG.corner_angle)

    def check(actions: np.ndarray, observations: np.ndarray) -> None:
        expected = np.array([single.act(observation) for observation in observations])
        assert actions.dtype == np.float32 and actions.shape == (N_GAMES, 2)
        off = np.abs(actions - expected)
        beyond = np.flatnonzero((off > ATOL).any(axis=1))
        assert np.all(off <= tolerance(single, observations, heading, beyond))
        if heading:
            np.testing.assert_allclose(np.hypot(*actions.T), 1.0, atol=1e-6)

    starts, seen = play(role, batched, [single] * N_GAMES, check, steps=60)
    assert starts >= 2 * N_GAMES  # every game restarted
    # Both mirror-image halves of the starts were played (the canonical frame reflects one).
    mirrored = [to_canonical(row, CONFIG.corner_angle)[1] for rows in seen for row in rows]
    assert 0.2 < np.mean(mirrored) < 0.8
    if canonical:
        # The model's raw action on the game's own observation is not what it plays there.
        rows = np.concatenate(seen)[np.array(mirrored)]
        raw = single._model.predict(rows, deterministic=True)[0]
        assert np.abs(batched.act(rows) - raw).max() > 1000 * ATOL


def rllib_export(folder: Path, role: str, activations: list[str]) -> Path:
    """An RLlib module's export (`training.rllib.players`' layout: its JSON and tensors) with
    seeded random layers 10 -> 16 -> 4, small enough that most actions stay inside [-1, 1]."""
    path = folder / f"{role}.rllib.json"
    path.write_text(json.dumps({"format": 1, "role": role, "activations": activations}))
    generator = torch.Generator().manual_seed(0)
    tensors = {}
    for k, (width_in, width_out) in enumerate([(10, 16), (16, 4)]):
        tensors[f"{k}.weight"] = 0.5 * torch.randn((width_out, width_in), generator=generator)
        tensors[f"{k}.bias"] = 0.1 * torch.randn((width_out,), generator=generator)
    torch.save(tensors, weights_path(path))
    return path


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_an_rllib_export_acts_in_every_game_as_its_rllib_player(
    tmp_path: Path, activation: str
) -> None:
    path = rllib_export(tmp_path, "pursuer", [activation, "linear"])
    batched = batched_player(str(path), "pursuer", CONFIG, N_GAMES, seed=0)
    assert isinstance(batched, BatchedPolicyPlayer)
    single = RLlibPlayer(path, "pursuer")
    inside = []

    def check(actions: np.ndarray, observations: np.ndarray) -> None:
        expected = np.array([single.act(observation) for observation in observations])
        assert actions.dtype == np.float32 and actions.shape == (N_GAMES, 2)
        np.testing.assert_allclose(actions, expected, rtol=0.0, atol=ATOL)
        inside.append(np.abs(actions) < 1.0)

    starts, _ = play("pursuer", batched, [single] * N_GAMES, check, steps=60)
    assert starts >= 2 * N_GAMES
    assert 0.2 < np.mean(inside) < 1.0  # compared mostly before the clip to [-1, 1]
    with pytest.raises(ValueError, match=r"shape \(N, 10\)"):
        batched.act(np.zeros((4, 9), dtype=np.float32))


POOLS = {
    # role: specs (model names stand for their saved files; no heading actions, so ATOL holds)
    "evader": ["plan_aware", "random", "shadow_seeking", "ppo_evader_canonical"],
    "pursuer": ["analytic", "ppo_pursuer", "star_seeking"],
}


@pytest.mark.parametrize("role", sorted(POOLS))
def test_a_pool_plays_each_game_as_env_gs_opponent_pool(models, role: str) -> None:
    specs = [str(models[s]) if s in models else s for s in POOLS[role]]
    seed = 3
    pool = batched_pool(specs, role, CONFIG, N_GAMES, seed)
    assert isinstance(pool, BatchedOpponentPool)
    # Env g of make_vec_env plays against OpponentPool(specs, ..., seed + g).
    singles = [OpponentPool(specs, role, CONFIG, seed + g) for g in range(N_GAMES)]
    draws = []
    is_model = np.array([s.endswith(".zip") for s in specs])

    def check(actions: np.ndarray, observations: np.ndarray) -> None:
        current = np.array([single.current for single in singles])
        assert np.array_equal(pool.current, current)
        draws.append(current)
        expected = np.array([singles[g].act(observations[g]) for g in range(N_GAMES)])
        assert actions.dtype == np.float32
        exact = ~is_model[current]
        assert np.array_equal(actions[exact], expected[exact])
        np.testing.assert_allclose(actions, expected, rtol=0.0, atol=ATOL)

    starts, _ = play(role, pool, singles, check)
    assert starts >= 3 * N_GAMES
    # Every member played, and games drew differently from one another.
    assert set(np.concatenate(draws).tolist()) == set(range(len(specs)))
    assert len({tuple(column) for column in np.array(draws).T}) > 1


def test_a_pool_in_the_sb3_vec_env_plays_the_pymunk_envs_episodes() -> None:
    """RoleVecEnv against a pool of pursuers, and SB3's DummyVecEnv of pymunk envs each against
    env g's OpponentPool, replaying the same starts: the same observations, rewards and ends."""
    config = GameConfig(corner_angle=1.7, max_cycles=30)
    specs, seed, n = ["analytic", "star_seeking"], 4, 6
    pool = batched_pool(specs, "pursuer", config, n, seed)
    venv = RoleVecEnv("evader", pool, n_games=n, config=config, seed=seed)
    games = venv.vector.game.games
    first = venv.reset()
    starts: list[list[tuple[tuple, tuple]]] = [[] for _ in range(n)]

    def record(index: np.ndarray) -> None:
        for g in index:
            starts[g].append((tuple(games.pursuer_start[g]), tuple(games.evader_start[g])))

    record(np.arange(n))
    rng = np.random.default_rng(5)
    history, drawn = [], set()
    for _ in range(100):
        angle = rng.uniform(-np.pi, np.pi, n)
        actions = np.stack([np.cos(angle), np.sin(angle)], axis=1).astype(np.float32)
        history.append((actions, venv.step(actions)))
        record(np.flatnonzero(games.steps == 0))
        drawn.update(pool.current.tolist())

    class Replay(SingleAgentEnv):
        def __init__(self, game: int) -> None:
            pool = OpponentPool(specs, "pursuer", config, seed + game)
            super().__init__("evader", pool, config=config)
            self.starts = list(starts[game])

        def reset(self, **kwargs: Any) -> Any:
            pursuer, evader = self.starts.pop(0)
            return super().reset(options={"pursuer": pursuer, "evader": evader})

    reference = DummyVecEnv([lambda g=g: Replay(g) for g in range(n)])
    assert np.array_equal(reference.reset(), first)
    for actions, (observations, rewards, dones, _) in history:
        ref_observations, ref_rewards, ref_dones, _ = reference.step(actions)
        assert np.array_equal(observations, ref_observations)
        assert np.array_equal(rewards, ref_rewards)
        assert np.array_equal(dones, ref_dones)
    assert sum(len(s) for s in starts) >= 3 * n
    assert drawn == {0, 1}


def test_pool_draws_are_uniform_and_seeded() -> None:
    specs = ["analytic", "analytic_feedback", "star_seeking"]
    n = 8
    observations = BatchedGame(n, CONFIG, seed=0).reset()

    def draws(seed: int) -> np.ndarray:
        pool = BatchedOpponentPool(specs, "pursuer", CONFIG, n, seed)
        out = []
        for _ in range(150):
            pool.reset(np.arange(n), observations)
            out.append(pool.current.copy())
        return np.array(out)

    first = draws(5)
    assert np.array_equal(first, draws(5))
    assert not np.array_equal(first, draws(6))
    counts = np.bincount(first.ravel(), minlength=len(specs))
    # 1,200 uniform draws of 3: each count is 400 +- 16.3 (one standard deviation).
    assert np.all(np.abs(counts - 400) < 5 * 16.3)
    # Resetting some games draws for those games only.
    pool = BatchedOpponentPool(specs, "pursuer", CONFIG, n, 5)
    pool.reset(np.arange(n), observations)
    before = pool.current.copy()
    for _ in range(20):
        pool.reset(np.array([2, 5]), observations)
    kept = np.setdiff1d(np.arange(n), [2, 5])
    assert np.array_equal(pool.current[kept], before[kept])


def test_a_pool_of_one_is_that_opponents_batched_player(models) -> None:
    assert isinstance(batched_pool(["analytic"], "pursuer", CONFIG, 4, 0), BatchedDominantPursuer)
    assert isinstance(batched_pool(["shadow_seeking"], "evader", CONFIG, 4, 0), PerGamePlayers)
    path = str(models["ppo_evader_heading"])
    assert isinstance(batched_pool([path], "evader", CONFIG, 4, 0), BatchedPolicyPlayer)


def test_pools_and_model_players_refuse_bad_input(models) -> None:
    with pytest.raises(ValueError, match="at least one opponent"):
        batched_pool([], "evader", CONFIG, 4, 0)
    with pytest.raises(ValueError, match="evader must be one of"):
        batched_pool(["plan_aware", "analytic"], "evader", CONFIG, 4, 0)
    with pytest.raises(ValueError, match="was trained as the evader, not as the pursuer"):
        batched_pool(["analytic", str(models["ppo_evader_heading"])], "pursuer", CONFIG, 4, 0)
    for bad in (0, True, 2.0):
        with pytest.raises(ValueError, match="n_games must be a whole number >= 1"):
            batched_pool(["analytic", "star_seeking"], "pursuer", CONFIG, bad, 0)
    pool = batched_pool(["analytic", "star_seeking"], "pursuer", CONFIG, 4, 0)
    with pytest.raises(ValueError, match="game 0 has not started"):
        pool.act(np.zeros((4, 10), dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(4, 10\)"):
        pool.act(np.zeros((3, 10), dtype=np.float32))
    player = batched_player(str(models["ppo_evader_heading"]), "evader", CONFIG, 4, 0)
    with pytest.raises(ValueError, match=r"shape \(N, 10\)"):
        player.act(np.zeros((4, 9), dtype=np.float32))
    with pytest.raises(TypeError, match=r"must have actions\(observations\)"):
        BatchedPolicyPlayer(make_player("analytic", "pursuer", CONFIG))
