"""The vector APIs on the batched engine against the libraries' own vector envs.

SB3's `DummyVecEnv` and Gymnasium's `SyncVectorEnv` (same-step autoreset) of single-agent pymunk
envs are the references: each sub-env replays the starts the batched engine drew, in order, so
both sides play the same episodes with the same learner actions and the same opponent, and must
give the same observations, rewards, flags, final observations and infos.
"""

from __future__ import annotations

import doctest
from collections import deque
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from corner_env import CornerRushEvader, GameConfig, SingleAgentEnv, StarSeekingPursuer
from corner_env.vector import PerGamePlayers, RoleVectorEnv, TwoRoleVectorEnv
from corner_env.vector_sb3 import RoleVecEnv

CONFIG = GameConfig(corner_angle=1.3, max_cycles=40)
N_GAMES = 6
N_STEPS = 150
SCRIPTED = {"pursuer": CornerRushEvader, "evader": StarSeekingPursuer}  # the opponent of a role


class ReplayStarts(gymnasium.Wrapper):
    """Starts every episode from the next (pursuer, evader) of `starts`."""

    def __init__(self, env: gymnasium.Env, starts: list[tuple[tuple, tuple]]) -> None:
        super().__init__(env)
        self.starts = deque(starts)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        pursuer, evader = self.starts.popleft()
        return self.env.reset(options={"pursuer": pursuer, "evader": evader})


def batched_run(role: str, make: Any) -> tuple[list, list[list]]:
    """Step a batched vector env; return its step results and every game's starts in order."""
    venv = make(
        role,
        PerGamePlayers(SCRIPTED[role], N_GAMES, CONFIG),
        n_games=N_GAMES,
        config=CONFIG,
        seed=7,
    )
    vector = venv.vector if isinstance(venv, RoleVecEnv) else venv
    games = vector.game.games
    first = venv.reset() if isinstance(venv, RoleVecEnv) else venv.reset()[0]

    def starts_now(index: np.ndarray) -> list:
        return [
            (tuple(games.pursuer_start[g].tolist()), tuple(games.evader_start[g].tolist()))
            for g in index
        ]

    starts = [[start] for start in starts_now(np.arange(N_GAMES))]
    rng = np.random.default_rng(3)
    results = [first]
    for _ in range(N_STEPS):
        actions = rng.uniform(-1.5, 1.5, (N_GAMES, 2)).astype(np.float32)
        result = venv.step(actions)
        results.append((actions, result))
        restarted = np.flatnonzero(games.steps == 0)
        for game, start in zip(restarted, starts_now(restarted), strict=True):
            starts[game].append(start)
    return results, starts


def single_envs(role: str, starts: list[list]) -> list:
    return [
        lambda g=g: ReplayStarts(
            SingleAgentEnv(role, SCRIPTED[role](CONFIG), config=CONFIG), starts[g]
        )
        for g in range(N_GAMES)
    ]


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_sb3_vec_env_plays_as_dummy_vec_env(role: str) -> None:
    results, starts = batched_run(role, RoleVecEnv)
    reference = DummyVecEnv(single_envs(role, starts))
    assert np.array_equal(reference.reset(), results[0])
    ended = 0
    for actions, (observations, rewards, dones, infos) in results[1:]:
        ref_observations, ref_rewards, ref_dones, ref_infos = reference.step(actions)
        assert np.array_equal(observations, ref_observations)
        assert np.array_equal(rewards, ref_rewards)
        assert np.array_equal(dones, ref_dones)
        for game in np.flatnonzero(dones):
            ended += 1
            ours, theirs = infos[game], ref_infos[game]
            assert np.array_equal(ours["terminal_observation"], theirs["terminal_observation"])
            for key in ("TimeLimit.truncated", "los", "time", "outcome"):
                assert ours[key] == theirs[key], key
            assert ours["pursuer_position"] == theirs["pursuer_position"]
    assert ended >= N_GAMES  # every game ended at least once, and was restarted


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_gymnasium_vector_env_plays_as_sync_vector_env(role: str) -> None:
    results, starts = batched_run(role, RoleVectorEnv)
    reference = SyncVectorEnv(single_envs(role, starts), autoreset_mode=AutoresetMode.SAME_STEP)
    ref_observations, _ = reference.reset()
    assert np.array_equal(ref_observations, results[0])
    ended = 0
    for actions, (observations, rewards, terminations, truncations, infos) in results[1:]:
        ref = reference.step(actions)
        for ours, theirs in zip(
            (observations, rewards, terminations, truncations), ref[:4], strict=True
        ):
            assert np.array_equal(ours, theirs)
        ref_infos = ref[4]
        assert np.array_equal(infos["los"], ref_infos["los"])
        assert np.array_equal(infos["time"], ref_infos["time"])
        if "final_obs" in ref_infos:
            assert np.array_equal(infos["_final_obs"], ref_infos["_final_obs"])
            for game in np.flatnonzero(ref_infos["_final_obs"]):
                ended += 1
                assert np.array_equal(infos["final_obs"][game], ref_infos["final_obs"][game])
                for key in ("los", "time", "outcome"):
                    assert infos["final_info"][key][game] == ref_infos["final_info"][key][game]
        else:
            assert "final_obs" not in infos
    assert ended >= N_GAMES


def test_ppo_trains_on_the_sb3_vec_env() -> None:
    venv = VecMonitor(
        RoleVecEnv(
            "evader",
            PerGamePlayers(StarSeekingPursuer, 32, CONFIG),
            n_games=32,
            config=CONFIG,
            seed=0,
        )
    )
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=1024)
    assert model.num_timesteps >= 1024
    assert len(model.ep_info_buffer) > 0  # episodes ended, were reported, and restarted


def test_two_roles_zero_sum_and_restarted() -> None:
    envs = TwoRoleVectorEnv(4, GameConfig(max_cycles=3), seed=0)
    observations, _ = envs.reset()
    for _ in range(3):
        actions = {"pursuer": np.zeros((4, 2)), "evader": np.zeros((4, 2))}
        observations, rewards, terminations, truncations, infos = envs.step(actions)
        assert np.array_equal(rewards["evader"], -rewards["pursuer"])
        assert np.array_equal(observations["pursuer"], observations["evader"])
    # Standing still for 3 steps: every game times out and starts again.
    assert truncations.all() and not terminations.any()
    assert infos["_final_obs"].all()
    assert np.allclose(infos["final_obs"][:, 8], 1.0)  # the horizon's observation
    assert np.array_equal(observations["pursuer"][:, 8], np.zeros(4))  # the new start's
    assert list(infos["final_info"]["outcome"]) == ["timeout"] * 4


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="role must be"):
        RoleVectorEnv("observer", PerGamePlayers(CornerRushEvader, 2), n_games=2)
    with pytest.raises(ValueError, match="opponent must have act"):
        RoleVectorEnv("pursuer", object(), n_games=2)
    with pytest.raises(ValueError, match="opponent plays 3 games but n_games is 5"):
        RoleVectorEnv("evader", PerGamePlayers(StarSeekingPursuer, 3), n_games=5)
    envs = TwoRoleVectorEnv(2, seed=0)
    envs.reset()
    with pytest.raises(ValueError, match="'pursuer' and 'evader'"):
        envs.step({"pursuer": np.zeros((2, 2))})


def test_the_modules_examples_run() -> None:
    import corner_env.batched
    import corner_env.vector

    for module in (corner_env.batched, corner_env.vector):
        assert doctest.testmod(module).failed == 0


def test_the_package_exports_the_batched_api_on_first_use() -> None:
    import corner_env
    import corner_env.batched
    import corner_env.vector

    assert corner_env.BatchedGame is corner_env.batched.BatchedGame
    assert {"BatchedGame", "RoleVectorEnv", "TwoRoleVectorEnv", "PerGamePlayers"} <= set(
        corner_env.__all__
    ) & set(dir(corner_env))
    assert corner_env.TwoRoleVectorEnv is corner_env.vector.TwoRoleVectorEnv
    with pytest.raises(AttributeError, match="no attribute 'Batched'"):
        _ = corner_env.Batched


def test_the_benchmark_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks import bench_batched

    bench_batched.main(["--seconds", "0.01", "--sizes", "2", "--ppo-steps", "0"])
    table = capsys.readouterr().out
    assert "| BatchedGame | 2 |" in table
    assert "| pymunk env (parallel API) | 1 |" in table


def test_training_factory_makes_the_batched_vec_env() -> None:
    from training.args import AlgoArgs, GameArgs
    from training.layers.vec_envs import make_vec_env
    from training.layers.wrappers import as_heading

    game = GameArgs(winnable_starts=False, max_cycles=40)

    def batched(heading_actions: bool) -> Any:
        return make_vec_env(
            "evader", ["analytic"], game, n_envs=16, seed=0, vec_env="batched",
            heading_actions=heading_actions,
        )  # fmt: skip

    venv = batched(heading_actions=True)
    model = AlgoArgs(n_steps=16, batch_size=64, n_epochs=1).build(venv, 0, None)
    model.learn(512)
    assert model.num_timesteps >= 512
    # Heading actions: the same games as plain ones given as_heading of each action.
    headed, plain = batched(heading_actions=True), batched(heading_actions=False)
    assert np.array_equal(headed.reset(), plain.reset())
    rng = np.random.default_rng(0)
    for _ in range(30):
        actions = rng.uniform(-2.0, 2.0, (16, 2)).astype(np.float32)
        actions[0] = 0.0
        ours = headed.step(actions)
        theirs = plain.step(np.array([as_heading(a) for a in actions]))
        assert all(np.array_equal(a, b) for a, b in zip(ours[:3], theirs[:3], strict=True))
    # The rest of the training scripts' stack: tests/test_batched_training.py.


def test_a_batched_opponent_for_other_game_counts_is_refused() -> None:
    """Regression: IndexError deep in the opponent's reset, not a ValueError naming the sizes."""
    from policies.batched_players import BatchedDominantPursuer

    with pytest.raises(ValueError, match="plays 64 games but n_games is 256"):
        RoleVectorEnv("evader", BatchedDominantPursuer(CONFIG, 64), n_games=256, config=CONFIG)


def test_the_lazy_exports_import_without_the_batched_engine_loaded() -> None:
    """`from corner_env import BatchedGame` in a fresh process; the package alone loads no numba."""
    import subprocess
    import sys

    code = (
        "import sys, corner_env\n"
        "assert 'corner_env.batched' not in sys.modules\n"
        "from corner_env import BatchedGame\n"
        "print(BatchedGame.__module__)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "corner_env.batched"


def test_the_sb3_module_imports_the_vector_module_and_not_the_reverse() -> None:
    import ast
    from pathlib import Path

    import corner_env.vector

    tree = ast.parse(Path(corner_env.vector.__file__).read_text())
    imported = {
        node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    }
    assert "corner_env.vector_sb3" not in imported
    assert not hasattr(corner_env.vector, "RoleVecEnv")


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_make_vec_builds_the_engine_against_the_views_opponent(role: str) -> None:
    """`gymnasium.make_vec` of a Gymnasium id gives the engine's RoleVectorEnv; its game 0 plays
    the episode `gymnasium.make` of the same id plays from the same start with the same actions."""
    name = f"corner_env/CornerTracking{role.capitalize()}-v1"
    game = {"corner_angle": 1.3, "max_cycles": 40}
    envs = gymnasium.make_vec(name, num_envs=3, vectorization_mode="vector_entry_point", **game)
    assert isinstance(envs, RoleVectorEnv)
    assert envs.num_envs == 3 and envs.role == role
    observations, _ = envs.reset(seed=2)
    assert envs.observation_space.shape == (3, 10)
    games = envs.game.games
    start = {"pursuer": tuple(games.pursuer_start[0]), "evader": tuple(games.evader_start[0])}
    single = gymnasium.make(name, **game)
    observation, _ = single.reset(options=start)
    assert np.array_equal(observations[0], observation)
    rng = np.random.default_rng(0)
    for _ in range(game["max_cycles"]):
        actions = rng.uniform(-1.0, 1.0, (3, 2)).astype(np.float32)
        observations, rewards, terminations, truncations, infos = envs.step(actions)
        observation, reward, terminated, truncated, info = single.step(actions[0])
        assert rewards[0] == reward and terminations[0] == terminated
        assert truncations[0] == truncated
        if terminated or truncated:
            assert np.array_equal(infos["final_obs"][0], observation)
            assert infos["final_info"]["outcome"][0] == info["outcome"]
            break
        assert np.array_equal(observations[0], observation)
    else:
        pytest.fail("the episode did not end by the horizon")
    assert info["time"] > 0.05  # a start that ends at once would compare little


def test_make_vec_takes_an_opponent_and_a_config_not_both_ways() -> None:
    from policies.batched_players import BatchedCornerRushEvader

    opponent = BatchedCornerRushEvader(CONFIG, 4)
    envs = gymnasium.make_vec(
        "corner_env/CornerTrackingPursuer-v1", num_envs=4, opponent=opponent, config=CONFIG
    )
    assert envs.opponent is opponent and envs.config == CONFIG
    with pytest.raises(ValueError, match="not both"):
        gymnasium.make_vec("corner_env/CornerTrackingPursuer-v1", config=CONFIG, max_cycles=9)


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_make_vec_with_winnable_starts_starts_every_game_where_the_learner_wins(role: str) -> None:
    from policies import BatchedWinnableStarts, game_values
    from policies.starts import MIN_VALUE

    name = f"corner_env/CornerTracking{role.capitalize()}-v1"
    config = GameConfig(max_cycles=30)
    starts = BatchedWinnableStarts(config, 6, role=role)
    envs = gymnasium.make_vec(name, num_envs=6, starts=starts, config=config)
    games = envs.game.games
    envs.reset(seed=4)
    drawn = [(games.pursuer_start.copy(), games.evader_start.copy())]
    for _ in range(30):  # the horizon: every game ends and restarts at a new start
        envs.step(np.zeros((6, 2), dtype=np.float32))
    drawn.append((games.pursuer_start.copy(), games.evader_start.copy()))
    pursuers, evaders = (np.concatenate(column) for column in zip(*drawn, strict=True))
    value = game_values(pursuers, evaders)  # the default game's speeds and corner
    if role == "pursuer":
        assert (value.terminal == "star").all()
    else:  # the training scripts' rule (its margin: `winnable`'s own tests)
        assert np.isin(value.terminal, ["bar", "corner"]).all()
        assert (value.tracking_time >= MIN_VALUE).all()
    assert not np.array_equal(drawn[0][0], drawn[1][0])
    envs.reset(seed=4)
    assert np.array_equal(games.pursuer_start, drawn[0][0])  # the same seed, the same starts


def test_batched_winnable_starts_are_the_views_of_game_gs_seed() -> None:
    """Game g of the N-game sampler seeded s starts where the one-game sampler puts a view
    seeded s + g: one rule and one draw in both forms."""
    from policies import BatchedWinnableStarts, WinnableStarts

    pursuers, evaders = BatchedWinnableStarts(CONFIG, 3, role="pursuer", seed=8).draw(np.arange(3))
    for game in range(3):
        view = SingleAgentEnv("pursuer", config=CONFIG, starts=WinnableStarts("pursuer"))
        _, info = view.reset(seed=8 + game)
        assert info["pursuer_position"] == tuple(pursuers[game])
        assert info["evader_position"] == tuple(evaders[game])


def test_make_vec_refuses_starts_it_cannot_draw_with() -> None:
    from policies import BatchedWinnableStarts, WinnableRule, WinnableStarts

    name = "corner_env/CornerTrackingEvader-v1"
    with pytest.raises(ValueError, match="starts must be 'env', None or a batched start sampler"):
        gymnasium.make_vec(name, num_envs=2, starts="winnable")
    with pytest.raises(ValueError, match=r"one game's sampler, for the single-agent view"):
        gymnasium.make_vec(name, num_envs=2, starts=WinnableStarts("evader"))
    with pytest.raises(ValueError, match="draws for 4 games but n_games is 2"):
        gymnasium.make_vec(name, num_envs=2, starts=BatchedWinnableStarts(GameConfig(), 4))
    with pytest.raises(ValueError, match="draws starts of another game"):
        gymnasium.make_vec(
            name, num_envs=2, corner_angle=1.2, starts=BatchedWinnableStarts(GameConfig(), 2)
        )
    with pytest.raises(ValueError, match="rule is the rule of the evader's wins"):
        BatchedWinnableStarts(GameConfig(), 2, WinnableRule(), role="pursuer")
    envs = gymnasium.make_vec(name, num_envs=2, starts="env", seed=1)
    assert envs.game.starts is None
