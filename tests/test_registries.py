"""The registries: scripted players by name, learning algorithms, hyperparameter presets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC

from corner_env import GameConfig, raw_env
from policies import RandomEvader
from training import train_evader
from training.args import AlgoArgs, GameArgs
from training.cli import parse
from training.evaluation import score_cards
from training.layers.vec_envs import make_vec_env
from training.players import registry
from training.sb3.algorithms import ALGORITHMS, algorithm_of, algorithm_of_policy

PRESETS_FILE = Path(__file__).resolve().parents[1] / "training" / "sb3" / "hyperparameters.json"


def _env(n_envs: int = 2):
    return make_vec_env(
        "evader", ["analytic"], GameArgs(), n_envs=n_envs, seed=0, vec_env="batched"
    )


def test_a_new_scripted_evader_changes_no_card_and_no_default(monkeypatch) -> None:
    suite = score_cards.read_suite("default", first=2)
    before = score_cards.score("pursuer", "analytic", suite)
    monkeypatch.setitem(
        registry.SCRIPTED_PLAYERS,
        "another_random",
        registry.ScriptedPlayer("evader", "a second random evader", RandomEvader),
    )
    assert "another_random" in registry.scripted_names("evader")  # a player like the others
    assert registry.check_spec("another_random", "evader") == "another_random"
    after = score_cards.score("pursuer", "analytic", suite)
    assert after["opponents"] == before["opponents"] == list(score_cards.CARD_EVADERS)
    assert after == before
    assert "another_random" not in registry.DEFAULT_EVADERS
    assert "another_random" not in train_evader.TrainEvaderArgs().pursuer


def test_a_scripted_name_of_the_other_role_is_refused_with_the_roles_names() -> None:
    with pytest.raises(ValueError, match=r"evader must be one of \['corner_rush', 'plan_aware'"):
        registry.check_spec("analytic", "evader")


def test_the_batched_twins_play_as_one_player_per_game() -> None:
    config = GameConfig()
    starts = [raw_env().reset(seed=g)[0] for g in range(3)]  # each game's observations
    games = np.arange(3)
    for name, entry in registry.SCRIPTED_PLAYERS.items():
        observations = np.array([start[entry.role] for start in starts], dtype=np.float32)
        batched = registry.batched_player(name, entry.role, config, 3, seed=7)
        singles = [registry.make_player(name, entry.role, config, seed=7 + g) for g in games]
        batched.reset(games, observations)
        for player in singles:
            getattr(player, "reset", lambda: None)()  # the project's players reset or need not
        act = [getattr(p, "act", p) for p in singles]  # a player of the project or a callable
        want = np.array([a(o) for a, o in zip(act, observations, strict=True)])
        np.testing.assert_allclose(batched.act(observations), want, atol=1e-6, err_msg=name)


def test_each_preset_is_the_file_s_data_over_the_defaults() -> None:
    presets = json.loads(PRESETS_FILE.read_text())
    assert {"default", "pymunk_ppo", "sac"} <= set(presets)
    defaults = AlgoArgs()
    for name, data in presets.items():
        args = AlgoArgs(preset=name)
        for field, value in data.items():
            if field != "description":
                assert getattr(args, field) == value, (name, field)
        untouched = set(vars(defaults)) - set(data) - {"preset"}
        assert all(getattr(args, f) == getattr(defaults, f) for f in untouched), name


def test_the_command_line_selects_a_preset_and_overrides_it() -> None:
    args = parse(train_evader.TrainEvaderArgs, ["--preset", "pymunk_ppo", "--n-steps", "64"], None)
    assert (args.algo.n_steps, args.algo.batch_size) == (64, 256)
    assert parse(train_evader.TrainEvaderArgs, ["--preset", "sac"], None).algo.algorithm == "sac"


def test_presets_build_their_algorithm_with_their_hyperparameters() -> None:
    env = _env()
    ppo = AlgoArgs(preset="pymunk_ppo").build(env, seed=0, tensorboard_log=None)
    assert isinstance(ppo, PPO) and (ppo.n_steps, ppo.batch_size) == (512, 256)
    sac = AlgoArgs(preset="sac", buffer_size=5000).build(env, seed=0, tensorboard_log=None)
    assert isinstance(sac, SAC) and sac.buffer_size == 5000
    assert [algorithm_of(ppo), algorithm_of(sac)] == ["ppo", "sac"]
    env.close()


def test_a_saved_policy_s_module_names_its_algorithm() -> None:
    assert algorithm_of_policy(PPO.policy_aliases["MlpPolicy"].__module__) == "ppo"
    assert algorithm_of_policy(SAC.policy_aliases["MlpPolicy"].__module__) == "sac"
    assert algorithm_of_policy("elsewhere.policies") is None
    assert set(ALGORITHMS) == {"ppo", "sac"}


def test_an_off_policy_run_asks_sb3_for_a_step_of_every_env_per_rollout(tmp_path: Path) -> None:
    """SAC (off policy) collects one step of every env per rollout, so 300 steps on 2 envs are
    exactly 300; were it taken for on policy, the run would round up to whole 2 x n_steps
    rollouts (512). The count is what SB3 ran."""
    result = train_evader.main(
        [
            "--algorithm", "sac", "--learning-starts", "100", "--n-envs", "2", "--n-steps", "128",
            "--total-timesteps", "300", "--eval-every", "0", "--no-progress-bar",
            "--runs-dir", str(tmp_path / "runs"),
        ]
    )  # fmt: skip
    assert result.timesteps == 300
