"""Ray RLlib training (`training.rllib.self_play`) and its exported players
(`training.rllib.players`).

The loader's refusals run everywhere; the rest needs the distributed extra and skips without it.
The smoke test starts one local Ray (2 CPUs, no dashboard) and trains a few hundred steps.
"""

from __future__ import annotations

import itertools
import json
import pickle
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch

from corner_env import GameConfig, parallel_env
from policies.starts import draw_winnable_start
from training.players.registry import check_spec, make_player
from training.rllib.players import RLlibPlayer, export_module, module_state, weights_path

RAY_MISSING = "Ray RLlib is not installed (the distributed extra: pip install -e '.[distributed]')"


def _write_export(folder: Path, tensors: object, activations: list[str]) -> Path:
    path = folder / "evader.rllib.json"
    path.write_text(json.dumps({"format": 1, "role": "evader", "activations": activations}))
    with open(weights_path(path), "wb") as f:
        torch.save(tensors, f)
    return path


def _layers(widths: list[int], seed: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        name: torch.randn(shape, generator=g)
        for k, (a, b) in enumerate(itertools.pairwise(widths))
        for name, shape in ((f"{k}.weight", (b, a)), (f"{k}.bias", (b,)))
    }


class Trap:
    """Unpickling this writes a file: proof that a loader ran code from its input."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, ...]:
        return (Path.write_text, (self.marker, "ran"))


def test_player_is_the_closed_form_of_its_layers(tmp_path: Path) -> None:
    """tanh(W0 x + b0), then the mean of W1 h + b1, clipped to [-1, 1], written out in numpy."""
    tensors = _layers([10, 8, 4], seed=1)
    path = _write_export(tmp_path, tensors, ["tanh", "linear"])
    player = make_player(str(path), "evader", GameConfig())
    w0, b0, w1, b1 = (tensors[k].numpy().astype(np.float64) for k in tensors)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs = rng.uniform(-1, 1, 10).astype(np.float32)
        expected = np.clip((w1 @ np.tanh(w0 @ obs + b0) + b1)[:2], -1, 1)
        np.testing.assert_allclose(player(obs), expected, atol=1e-5)


def test_loader_runs_no_code_and_refuses_bad_exports(tmp_path: Path) -> None:
    marker = tmp_path / "ran.txt"
    trap = _write_export(tmp_path, {"0.weight": Trap(marker)}, ["linear"])
    with pytest.raises(ValueError, match="weights-only"):
        RLlibPlayer(trap)
    assert not marker.exists()
    # The same trap as plain pickle bytes in place of the tensors.
    weights_path(trap).write_bytes(pickle.dumps(Trap(marker), protocol=2))
    with pytest.raises(ValueError, match="weights-only"):
        check_spec(str(trap), "evader")
    assert not marker.exists()
    wrong_width = _write_export(tmp_path, _layers([9, 4], 0), ["linear"])
    with pytest.raises(ValueError, match="10-wide input"):
        RLlibPlayer(wrong_width)
    no_gaussian = _write_export(tmp_path, _layers([10, 2], 0), ["linear"])
    with pytest.raises(ValueError, match="must give 4 numbers"):
        RLlibPlayer(no_gaussian)
    good = _write_export(tmp_path, _layers([10, 4], 0), ["linear"])
    with pytest.raises(ValueError, match="trained as the evader, not the pursuer"):
        check_spec(str(good), "pursuer")
    with pytest.raises(ValueError, match="no exported RLlib module"):
        check_spec(str(tmp_path / "none.rllib.json"), "evader")
    with pytest.raises(ValueError, match=r"\.rllib\.json"):
        check_spec("nothing", "evader")


def _ppo_module(hiddens: list[int]) -> torch.nn.Module:
    pytest.importorskip("ray.rllib", reason=RAY_MISSING)
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import (
        DefaultPPOTorchRLModule,
    )
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    game = parallel_env()
    spec = RLModuleSpec(
        module_class=DefaultPPOTorchRLModule,
        observation_space=game.observation_space("evader"),
        action_space=game.action_space("evader"),
        model_config={"fcnet_hiddens": hiddens, "fcnet_activation": "tanh"},
    )
    torch.manual_seed(3)
    module = spec.build()
    with torch.no_grad():  # weights large enough that some actions leave [-1, 1]
        for p in module.parameters():
            p.mul_(3.0)
    return module


def test_exported_player_acts_as_rllib_module(tmp_path: Path) -> None:
    """The player against RLlib's own inference: forward_inference, then the deterministic
    action of its action distribution, clipped to the action space as RLlib's env runners do."""
    module = _ppo_module([16, 8])
    path = export_module(module, tmp_path / "evader.rllib.json", "evader")
    player = RLlibPlayer(path, "evader")
    rng = np.random.default_rng(1)
    obs = rng.uniform(-1, 1, (50, 10)).astype(np.float32)
    with torch.no_grad():
        out = module.forward_inference({"obs": torch.from_numpy(obs)})
        dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
        expected = np.clip(dist.to_deterministic().sample().numpy(), -1, 1)
    assert (np.abs(expected) == 1).any() and (np.abs(expected) < 1).any()
    got = np.array([player(o) for o in obs])
    np.testing.assert_allclose(got, expected, atol=1e-6)
    # The whole module's state comes back for --resume, value head included.
    state = module_state(path)
    assert state.keys() == module.state_dict().keys()
    for key, value in module.state_dict().items():
        assert torch.equal(state[key], value)


def _env(**env_config: object) -> object:
    pytest.importorskip("ray.rllib", reason=RAY_MISSING)
    from training.rllib.env import CornerTrackingMultiAgentEnv

    return CornerTrackingMultiAgentEnv(env_config)


def test_fixed_pursuer_plays_as_in_the_plain_game() -> None:
    """The env with the analytic pursuer held fixed against the plain parallel game, in which a
    DominantPursuer and a PlanAwareEvader play from the same winnable start: the same episode."""
    game_args = {"winnable_starts": True}
    env = _env(game=game_args, fixed={"pursuer": "analytic"})
    assert env.possible_agents == ["evader"]
    config = GameConfig()
    observations, _ = env.reset(seed=7)
    # The start the env drew: the first draw of a generator seeded 7.
    pursuer_start, evader_start, _ = draw_winnable_start(
        np.random.default_rng(7), config, env._rule
    )
    game = parallel_env(**asdict(config))
    plain, _ = game.reset(options={"pursuer": pursuer_start, "evader": evader_start})
    pursuer = make_player("analytic", "pursuer", config)
    evader = make_player("plan_aware", "evader", config)
    evader_twin = make_player("plan_aware", "evader", config)
    steps = 0
    while game.agents:
        np.testing.assert_array_equal(observations["evader"], plain["evader"])
        actions = {"pursuer": pursuer(plain["pursuer"]), "evader": evader(plain["evader"])}
        plain, rewards, terms, truncs, _ = game.step(actions)
        observations, env_rewards, env_terms, env_truncs, _ = env.step(
            {"evader": evader_twin(observations["evader"])}
        )
        assert env_rewards == {"evader": rewards["evader"]}
        assert env_terms["__all__"] == any(terms.values())
        assert env_truncs["__all__"] == any(truncs.values())
        steps += 1
    assert env_terms["__all__"] and steps > 5  # the plan-aware evader escapes


def test_a_game_that_ends_on_its_first_step_passes_rllibs_env_check() -> None:
    """RLlib checks every env runner's env with a reset and one random step, and refuses final
    observations of agents the env no longer lists (the flaky smoke test: a start whose game
    ended at once killed the env runner). With a horizon of one step every game ends there."""
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    env = _env(game={"winnable_starts": False, "max_cycles": 1})
    for _ in range(3):
        check_multiagent_environments(env)
        observations, _ = env.reset(seed=0)
        actions = {agent: np.zeros(2, np.float32) for agent in env.possible_agents}
        observations, _, _, truncated, _ = env.step(actions)
        assert truncated["__all__"] and set(observations) <= set(env.agents)


def test_same_seed_same_episode_and_self_play_has_both_agents() -> None:
    env = _env(game={"winnable_starts": False})
    assert env.possible_agents == ["pursuer", "evader"]
    episodes = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        trace = [obs["pursuer"]]
        rng = np.random.default_rng(0)
        for _ in range(30):
            actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents}
            obs, rewards, terms, truncs, _ = env.step(actions)
            assert rewards["pursuer"] == -rewards["evader"]
            if terms["__all__"] or truncs["__all__"]:
                break
            trace.append(obs["pursuer"])
        episodes.append(np.array(trace))
    np.testing.assert_array_equal(episodes[0], episodes[1])
    other, _ = env.reset(seed=12)
    assert not np.array_equal(other["pursuer"], episodes[0][0])


def test_bad_arguments_exit_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("ray.rllib", reason=RAY_MISSING)
    from training.rllib import self_play as rllib_self_play

    runs = tmp_path / "runs"
    deep = tmp_path / "deep"
    deep.mkdir()
    (deep / "progress.json").write_text("[" * 100_000 + "]" * 100_000)  # past the recursion limit
    for argv, message in [
        (["--pursuer", "analytic", "--evader", "plan_aware"], "both fixed"),
        (["--pursuer", "plan_aware"], "pursuer must be one of"),
        (["--minibatch-size", "300", "--train-batch-size", "200"], "must not exceed"),
        (["--resume", str(tmp_path)], "no readable progress.json"),
        (["--resume", str(deep)], "no readable progress.json"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            rllib_self_play.main([*argv, "--runs-dir", str(runs)])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err
    assert not runs.exists()


@pytest.fixture(scope="module")
def local_ray() -> object:
    ray = pytest.importorskip("ray", reason=RAY_MISSING)
    pytest.importorskip("ray.rllib", reason=RAY_MISSING)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def _learner_module(algo: object, role: str) -> torch.nn.Module:
    results = algo.learner_group.foreach_learner(lambda learner: learner.module[role])
    return next(iter(results)).get()


TINY = [
    "--train-batch-size", "200", "--minibatch-size", "100", "--num-epochs", "1",
    "--num-env-runners", "1", "--checkpoint-every", "200", "--net-arch", "16", "16",
]  # fmt: skip


@pytest.mark.slow
def test_smoke_train_export_evaluate_resume(
    local_ray: object, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """Self-play and evader-vs-analytic for two tiny iterations each: the run folder, players
    that training.evaluation.evaluate scores, and a resume that goes on from the checkpoint's
    steps."""
    from training.evaluation.evaluate import draw_starts, evaluate
    from training.rllib.self_play import RLlibArgs, build_config, main, restore_roles

    runs = tmp_path / "runs"
    vs_analytic = main(["--pursuer", "analytic", "--total-timesteps", "400", *TINY,
                        "--runs-dir", str(runs)])  # fmt: skip
    run = vs_analytic["run_dir"]
    assert run.name.startswith("rllib_evader__0__")
    assert set(vs_analytic["players"]) == {"evader"}
    assert vs_analytic["env_steps"] >= 400
    record = json.loads((run / "config.json").read_text())
    assert record["fixed"] == {"pursuer": "analytic"} and record["learning"] == ["evader"]
    assert any((run / "tb").iterdir())
    checkpoints = sorted((run / "checkpoints").iterdir())
    assert [c.name for c in checkpoints] == ["ppo_200_steps", "ppo_400_steps"]

    config = GameConfig()
    starts = draw_starts(config, 3, seed=5)
    evader = str(vs_analytic["players"]["evader"])
    report = evaluate("analytic", [evader], config, starts)
    assert len(report["episodes"][evader]) == 3

    resumed = main(["--pursuer", "analytic", "--total-timesteps", "600", *TINY,
                    "--resume", str(checkpoints[0]), "--runs-dir", str(runs)])  # fmt: skip
    assert json.loads((resumed["run_dir"] / "config.json").read_text())["resumed_from_steps"] == 200
    assert resumed["env_steps"] >= 600
    first = sorted((resumed["run_dir"] / "checkpoints").iterdir())[0]
    assert first.name == "ppo_400_steps"
    # A checkpoint of other layer widths is refused before a run folder is made.
    folders = sorted(runs.iterdir())
    with pytest.raises(SystemExit) as exit_info:
        main(["--pursuer", "analytic", "--total-timesteps", "600", *TINY[:-2], "32",
              "--resume", str(checkpoints[0]), "--runs-dir", str(runs)])  # fmt: skip
    assert exit_info.value.code == 2 and sorted(runs.iterdir()) == folders
    assert "does not fit these modules" in capsys.readouterr().err
    # What --resume loads: the checkpoint's weights, in the learners and in the env runners.
    args = RLlibArgs(pursuer="analytic", num_env_runners=1, net_arch=(16, 16))
    algo = build_config(args).build_algo()
    try:
        restore_roles(algo, ["evader"], checkpoints[0])
        saved = module_state(checkpoints[0] / "evader.rllib.json")
        for key, value in _learner_module(algo, "evader").state_dict().items():
            assert torch.equal(value, saved[key]), key
        # The env runners' inference-only copies get the policy path (their value head is unused).
        for key, value in algo.get_module("evader").state_dict().items():
            assert key.startswith("vf.") or torch.equal(value, saved[key]), key
    finally:
        algo.stop()

    self_play = main(["--total-timesteps", "200", *TINY, "--runs-dir", str(runs)])
    assert self_play["run_dir"].name.startswith("rllib_selfplay__0__")
    pursuer = str(self_play["players"]["pursuer"])
    report = evaluate(pursuer, [str(self_play["players"]["evader"]), "plan_aware"], config, starts)
    assert "suite" in report["summary"]
