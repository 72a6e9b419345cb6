"""Training and evaluation: real SB3 runs on tiny budgets into tmp_path, through the real CLIs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch

from corner_env import GameConfig, SingleAgentEnv, raw_env
from policies import DominantPursuer, tracking_time
from policies.starts import WinnableRule, WinnableStarts, draw_winnable_start
from training import self_play, train_evader, train_pursuer
from training.args import WIDE_HEADING_BOUND
from training.evaluation import evaluate, plots
from training.evaluation.evaluate import play_episode
from training.players.model_players import ModelPlayer
from training.players.registry import make_player
from training.runs import new_run_dir
from training.sb3.loop import checkpoint_step
from training.sb3.model_files import load_model

REPO = Path(__file__).resolve().parents[1]
# A budget that runs in seconds: 2 envs x 128 steps per PPO rollout.
TINY = [
    "--n-envs", "2", "--n-steps", "128", "--batch-size", "64", "--n-epochs", "2",
    "--eval-episodes", "2", "--no-progress-bar", "--winnable-starts",
]  # fmt: skip


def tiny(tmp_path: Path, steps: int = 256, *extra: str) -> list[str]:
    return [
        *TINY,
        "--total-timesteps", str(steps), "--eval-every", str(steps), "--checkpoint-every", "256",
        "--runs-dir", str(tmp_path / "runs"), *extra,
    ]  # fmt: skip


@pytest.fixture(scope="module")
def evader_run(tmp_path_factory: pytest.TempPathFactory):
    return train_evader.main(tiny(tmp_path_factory.mktemp("evader"), 512))


@pytest.fixture(scope="module")
def pursuer_run(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("pursuer")
    return train_pursuer.main(
        tiny(tmp, 256, "--evader", "plan_aware", "random", "--corner-features", "--canonical-frame")
    )


def test_evader_run_folder_holds_config_logs_checkpoints_and_model(evader_run) -> None:
    run = evader_run.run_dir
    assert run.name.startswith("evader__0__")
    assert evader_run.timesteps == 512
    config = json.loads((run / "config.json").read_text())
    assert config["role"] == "evader" and config["opponents"] == ["analytic"]
    assert config["args"]["run"]["total_timesteps"] == 512
    assert list((run / "tb").rglob("events.out.tfevents.*"))
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "ppo_256_steps.zip",
        "ppo_512_steps.zip",
    ]
    rows = (run / "eval.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,mean_ratio,median_ratio,min_ratio")
    assert [r.split(",")[0] for r in rows[1:]] == ["512"]
    model = load_model(evader_run.model_path)
    assert model.corner_tracking == {
        "role": "evader",
        "algorithm": "ppo",
        "heading_actions": True,
        "heading_bound": 1000.0,
        "canonical_frame": False,
        "game_parameters": False,
    }


def test_saved_models_play_in_the_evaluation(evader_run, pursuer_run, tmp_path: Path) -> None:
    out = tmp_path / "eval.json"
    evaluate.main(
        [
            "--pursuer", str(pursuer_run.model_path),
            "--evader", str(evader_run.model_path), "plan_aware",
            "--episodes", "3", "--winnable-starts", "--json", str(out), "--no-per-episode",
        ]
    )  # fmt: skip
    report = json.loads(out.read_text())
    assert set(report["summary"]) == {str(evader_run.model_path), "plan_aware", "suite"}
    for episodes in report["episodes"].values():
        assert len(episodes) == 3
        for e in episodes:
            assert 0.0 < float(e["tf_star"]) < 20.0  # winnable starts: finite, inside the horizon
            assert e["ratio"] == pytest.approx(e["tracking_time"] / float(e["tf_star"]))


def test_sac_pursuer_trains_and_is_loadable(tmp_path: Path) -> None:
    result = train_pursuer.main(
        tiny(
            tmp_path, 300, "--algorithm", "sac", "--learning-starts", "100", "--eval-every", "0",
            "--no-corner-features",
        )
    )  # fmt: skip
    assert result.timesteps >= 300
    assert load_model(result.model_path).corner_tracking["algorithm"] == "sac"
    # No replay buffer is saved: SB3 pickles it, and no pickle is ever loaded back.
    assert not list((result.run_dir / "checkpoints").glob("*.pkl"))
    # A pursuer trains in the canonical frame by default: playing it needs the game's corner angle.
    with pytest.raises(ValueError, match="canonical frame: give the game's corner_angle"):
        ModelPlayer(result.model_path, "pursuer").act(np.zeros(10, np.float32))
    player = ModelPlayer(result.model_path, "pursuer", GameConfig().corner_angle)
    assert player.act(np.zeros(10, np.float32)).shape == (2,)


def test_resume_continues_from_the_saved_step_count(evader_run, tmp_path: Path) -> None:
    checkpoint = evader_run.run_dir / "checkpoints" / "ppo_256_steps.zip"
    assert checkpoint_step(checkpoint) == 256 and load_model(checkpoint).num_timesteps == 256
    resumed = train_evader.main(tiny(tmp_path, 768, "--resume", str(checkpoint)))
    assert resumed.timesteps == 768
    assert resumed.run_dir != evader_run.run_dir  # a new folder; the old run is left as it was
    config = json.loads((resumed.run_dir / "config.json").read_text())
    assert config["resumed_from"] == str(checkpoint)
    # Steps 256..768 were trained here: checkpoints continue the count, none restarts at 0.
    names = sorted(p.name for p in (resumed.run_dir / "checkpoints").iterdir())
    assert names == ["ppo_512_steps.zip", "ppo_768_steps.zip"]
    with pytest.raises(SystemExit) as err:
        train_evader.main(tiny(tmp_path, 256, "--resume", str(checkpoint)))
    assert err.value.code == 2


def test_self_play_alternates_rounds_against_snapshots(tmp_path: Path) -> None:
    out = self_play.main(
        [
            *TINY, "--rounds", "2", "--steps-per-round", "256", "--eval-every", "0",
            "--final-episodes", "2", "--runs-dir", str(tmp_path), "--scripted-evader", "random",
        ]
    )  # fmt: skip
    root = out["run_dir"]
    assert sorted(p.name for p in root.iterdir() if p.is_dir()) == [
        "round_0_evader",
        "round_0_pursuer",
        "round_1_evader",
        "round_1_pursuer",
    ]
    second = json.loads((root / "round_1_pursuer" / "config.json").read_text())
    evaders = [str(root / f"round_{k}_evader" / "model.zip") for k in (0, 1)]
    assert second["opponents"] == ["random", *evaders]
    first_evader = json.loads((root / "round_0_evader" / "config.json").read_text())
    assert first_evader["opponents"] == ["analytic"]
    assert load_model(root / "round_1_evader" / "model.zip").num_timesteps == 512
    # Each side acts in its own script's heading box, the evader in train_evader's wide one.
    for role, bound in (("evader", WIDE_HEADING_BOUND), ("pursuer", 1.0)):
        for k in (0, 1):
            model = load_model(root / f"round_{k}_{role}" / "model.zip")
            assert model.action_space.high.tolist() == [bound, bound]
    rounds = json.loads((root / "rounds.json").read_text())
    assert [r["round"] for r in rounds] == [0, 1]


def test_same_seed_trains_the_same_model(tmp_path: Path) -> None:
    def run(k: int) -> dict[str, torch.Tensor]:
        result = train_pursuer.main(tiny(tmp_path / str(k), 256, "--evader", "plan_aware"))
        return load_model(result.model_path).policy.state_dict()

    first, second = run(0), run(1)
    assert all(torch.equal(first[k], second[k]) for k in first)


def test_evaluation_figures_are_reproducible(evader_run, tmp_path: Path) -> None:
    reports = []
    for k in range(2):
        out = tmp_path / f"{k}.json"
        evaluate.main(
            ["--evader", str(evader_run.model_path), "random", "--episodes", "4", "--seed", "7",
             "--json", str(out), "--no-per-episode"]
        )  # fmt: skip
        reports.append(json.loads(out.read_text()))
    assert reports[0] == reports[1]
    again = tmp_path / "starts.json"
    again.write_text(json.dumps(reports[0]["episodes"]["random"]))
    from_file = tmp_path / "file.json"
    evaluate.main(["--evader", "random", "--starts", str(again), "--json", str(from_file)])
    assert json.loads(from_file.read_text())["summary"] == {
        "random": reports[0]["summary"]["random"]
    }


def test_analytic_pursuer_holds_sight_until_tf_star_on_winnable_starts() -> None:
    report = evaluate.main(
        ["--evader", "plan_aware", "--episodes", "8", "--winnable-starts",
         "--winnable-terminals", "bar", "--no-per-episode"]
    )  # fmt: skip
    summary = report["summary"]["plan_aware"]
    assert summary["rated"] == 8
    # The guarantee, up to one step of discretisation; the plan-aware evader makes it tight.
    assert summary["min_ratio"] >= 1.0 - 1e-9
    assert summary["mean_ratio"] < 1.1


def test_winnable_starts_are_won_by_the_evader_in_time() -> None:
    config = GameConfig()
    rng = np.random.default_rng(0)
    for _ in range(10):
        p, e, t = draw_winnable_start(rng, config, WinnableRule(("bar",)))
        value = tracking_time(p, e)
        assert float(value.tracking_time) == pytest.approx(t)
        assert 0.0 < t < config.horizon and value.terminal == "bar"
    env = SingleAgentEnv(
        "evader", DominantPursuer(config), config=config, starts=WinnableStarts("evader")
    )

    def three() -> list[tuple[float, float]]:
        starts = [env.reset(seed=3)[1]["evader_position"]]
        return starts + [env.reset()[1]["evader_position"] for _ in range(2)]

    first = three()
    assert first == three() and first[0] != first[1]


def test_run_folders_never_overwrite(tmp_path: Path) -> None:
    first = new_run_dir(tmp_path, "x", 0)
    second = new_run_dir(tmp_path, "x", 0)
    assert first != second and first.is_dir() and second.is_dir()
    with pytest.raises(ValueError, match="experiment"):
        new_run_dir(tmp_path, "a/b", 0)


def test_plots_draw_learning_curves_and_trajectories(evader_run, tmp_path: Path) -> None:
    curve = plots.main(
        ["curve", str(evader_run.run_dir / "eval.csv"), "--out", str(tmp_path / "c.png")]
    )
    paths = plots.main(
        ["trajectories", "--evader", str(evader_run.model_path), "--episodes", "2",
         "--winnable-starts", "--out", str(tmp_path / "t.png")]
    )  # fmt: skip
    for png in (curve, paths):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("module", "argv", "message"),
    [
        (train_evader, ["--total-timesteps", "0"], "total_timesteps must be a whole number >= 1"),
        (train_evader, ["--pursuer", "plan_aware"], "pursuer must be one of"),
        (train_evader, ["--corner-angle", "4"], "corner_angle must lie in (0, pi)"),
        (train_evader, ["--resume", "nowhere.zip"], "no saved model at 'nowhere.zip'"),
        (train_evader, ["--gamma", "1.5"], "gamma must lie in (0, 1]"),
        (train_evader, ["--winnable-starts", "--winnable-terminals", "star"], "invalid choice"),
        (evaluate, ["--winnable-margin", "-1"], "winnable_margin must be a whole number of steps"),
        (train_pursuer, ["--evader", "analytic"], "evader must be one of"),
        (train_pursuer, ["--n-envs", "0"], "n_envs must be a whole number >= 1"),
        (train_pursuer, ["--experiment", "a b"], "experiment must be letters"),
        (self_play, ["--rounds", "0"], "rounds must be a whole number >= 1"),
        (self_play, ["--scripted-pursuer", "random"], "pursuer must be one of"),
        (self_play, ["--evader-heading-bound", "0.5"], "evader_heading_bound must lie in [1, 1e"),
        (train_evader, ["--imitation-rounds", "2"], "imitation_rounds takes effect only with"),
        (train_pursuer, ["--imitation-log-std", "None"], "imitation_log_std takes effect only"),
        (evaluate, ["--episodes", "0"], "episodes must be a whole number >= 1"),
        (evaluate, ["--pursuer", "plan_aware"], "pursuer must be one of"),
        (evaluate, ["--evader-speed", "-1"], "evader_speed must be a positive"),
        (evaluate, ["--starts", "missing.json"], "starts file 'missing.json' cannot be read"),
        (plots, ["bogus"], "first argument must be one of"),
        (plots, ["curve", "missing.csv"], "no file at 'missing.csv'"),
        (plots, ["trajectories", "--episodes", "40"], "episodes must be a whole number in [1, 12]"),
    ],
)
def test_clis_reject_bad_arguments(module, argv, message, capsys) -> None:
    with pytest.raises(SystemExit) as err:
        module.main(argv)
    assert err.value.code == 2
    assert message in capsys.readouterr().err


def test_a_model_of_the_wrong_role_is_refused(evader_run, capsys) -> None:
    with pytest.raises(SystemExit):
        evaluate.main(["--pursuer", str(evader_run.model_path), "--episodes", "1"])
    assert "trained as the evader, not as the pursuer" in capsys.readouterr().err


@pytest.mark.slow
def test_ctrl_c_saves_a_checkpoint(tmp_path: Path) -> None:
    command = [
        sys.executable, "-m", "training.train_evader", *TINY, "--total-timesteps", "10000000",
        "--eval-every", "0", "--runs-dir", str(tmp_path), "--vec-env", "subproc",
    ]  # fmt: skip
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    # A session of its own, so that the signal goes to the whole group, workers included, as a
    # Ctrl-C in a terminal does.
    proc = subprocess.Popen(
        command, cwd=REPO, env=env, stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob("*/tb/*/events.*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(2.0)  # into the training loop, past the first rollouts
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # leave no trainer or workers behind
        raise
    assert proc.returncode == 130, out
    (checkpoint,) = tmp_path.glob("*/checkpoints/ppo_*_steps.zip")
    steps = checkpoint_step(checkpoint)
    assert steps is not None and steps > 0 and load_model(checkpoint).num_timesteps == steps
    assert f"--resume {checkpoint}" in out


@pytest.mark.slow
def test_demo_trains_an_evader_and_writes_its_figures(tmp_path: Path) -> None:
    from training import demo

    demo.main(
        ["--episodes", "2", "--train-steps", "1024", "--learned-episodes", "3",
         "--out", str(tmp_path)]
    )  # fmt: skip
    for name in ("learning_curve.png", "learned_trajectories.png", "partition.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    report = json.loads((tmp_path / "learned_evader.json").read_text())
    assert report["pursuer"] == "analytic" and len(report["evaders"]) == 2
    (model,) = tmp_path.glob("runs/demo_evader__0__*/model.zip")
    assert load_model(model).num_timesteps >= 1024


def test_corner_features_are_the_positions_in_polar_form(pursuer_run) -> None:
    import torch

    from training.features import CornerFeatures

    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (50, 10)).astype(np.float32)
    obs[0, 2:4] = 0.0  # an evader on the corner: no direction
    space = gymnasium.spaces.Box(-1.0, 1.0, (10,), dtype=np.float32)
    features = CornerFeatures(space)(torch.as_tensor(obs)).numpy()
    assert features.shape == (50, 22)
    np.testing.assert_array_equal(features[:, :10], obs)
    for k in range(4):
        x, y = obs[:, 2 * k].astype(float), obs[:, 2 * k + 1].astype(float)
        r = np.hypot(x, y)
        cos, sin, dist = features[:, 10 + 3 * k : 13 + 3 * k].T
        np.testing.assert_allclose(dist, r, rtol=1e-6)
        ok = r > 0
        np.testing.assert_allclose(cos[ok], np.cos(np.arctan2(y, x))[ok], atol=1e-6)
        np.testing.assert_allclose(sin[ok], np.sin(np.arctan2(y, x))[ok], atol=1e-6)
    assert features[0, 13] == features[0, 14] == 0.0
    # The saved pursuer carries the extractor and gives it the raw observation.
    model = load_model(pursuer_run.model_path)
    assert isinstance(model.policy.features_extractor, CornerFeatures)


def test_canonical_frame_players_act_as_mirror_images(pursuer_run) -> None:
    """A model trained in the canonical frame plays a start and its mirror image (across S*'s
    bisector) as mirror images of each other: it sees the same game both times."""
    from corner_env.geometry import reflect_across_bisector

    config = GameConfig(corner_angle=1.2)
    player = make_player(str(pursuer_run.model_path), "pursuer", config)
    evader = make_player("corner_rush", "evader", config)
    game = raw_env(corner_angle=1.2)

    def trajectory(p, e):
        return np.array(play_episode(game, player, evader, (p, e), record=True).trajectory)

    p, e = (2.0, -3.0), (-0.5, 2.5)
    mp, me = (tuple(reflect_across_bisector(x, 1.2)) for x in (p, e))
    ours, mirrored = trajectory(p, e), trajectory(mp, me)
    assert len(ours) > 5 and len(ours) == len(mirrored)
    back = reflect_across_bisector(mirrored.reshape(-1, 2, 2), 1.2).reshape(-1, 4)
    np.testing.assert_allclose(back, ours, atol=1e-3)


def test_a_resumed_run_keeps_its_name_and_evaluation_unless_told_otherwise(tmp_path: Path) -> None:
    from training.args import RunArgs
    from training.sb3.loop import inherit_run_settings, resumed_run_settings

    run = tmp_path / "evader_ppo__0__20260101T000000"
    (run / "checkpoints").mkdir(parents=True)
    saved = {"experiment": "evader_ppo", "eval_every": 100_000, "eval_episodes": 60}
    (run / "config.json").write_text(json.dumps({"args": {"run": saved}}))
    for checkpoint in (run / "model.zip", run / "checkpoints" / "ppo_256_steps.zip"):
        assert resumed_run_settings(checkpoint) == saved
    inherited = inherit_run_settings(RunArgs(), saved)
    assert (inherited.experiment, inherited.eval_every, inherited.eval_episodes) == (
        "evader_ppo", 100_000, 60,
    )  # fmt: skip
    given = inherit_run_settings(RunArgs(experiment="longer", eval_every=5_000), saved)
    assert (given.experiment, given.eval_every, given.eval_episodes) == ("longer", 5_000, 60)
    # A config.json is data: values the command line would refuse are refused, not taken.
    for bad in ({"experiment": "../elsewhere"}, {"eval_every": -1}, {"eval_episodes": "60"}):
        with pytest.raises(ValueError, match=r"its config\.json: "):
            inherit_run_settings(RunArgs(), bad)
    (run / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"config\.json .* is not JSON"):
        resumed_run_settings(run / "model.zip")
    assert resumed_run_settings(tmp_path / "elsewhere" / "model.zip") == {}


def test_a_run_trains_whole_rollouts_and_says_who_trains_where(tmp_path: Path, capsys) -> None:
    # 2 envs x 128 steps per rollout: 300 steps asked for are 2 whole rollouts, 512 steps.
    result = train_evader.main(tiny(tmp_path, 300))
    assert result.timesteps == 512
    out = capsys.readouterr().out
    assert (
        f"training the evader against analytic for 512 steps (512 in all) in {result.run_dir}"
        in out
    )


def test_the_winnable_rule_binds_the_game_only_where_it_draws_the_starts() -> None:
    from training.args import GameArgs

    # A one-step horizon is shorter than the least value a winnable start needs (1 s)...
    with pytest.raises(ValueError, match="winnable_min_value must be below the horizon"):
        GameArgs(max_cycles=1).config()
    # ...which matters only with winnable starts; the rule's own fields are checked either way.
    assert GameArgs(max_cycles=1, winnable_starts=False).config().max_cycles == 1
    with pytest.raises(ValueError, match="winnable_margin"):
        GameArgs(winnable_starts=False, winnable_margin=-1).config()
