"""Imitation of the analytic players (`training.sb3.imitation`): labels in the learner's frame, the
fit, DAgger's rollouts by the learner, and the `--imitate` option of the training scripts."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from corner_env import CornerRushEvader, GameConfig, SingleAgentEnv
from policies import DominantPursuer, plan_pursuit
from policies.starts import WinnableStarts, winnable
from training.args import AlgoArgs, GameArgs
from training.layers.game_randomisation import GameDraw
from training.layers.vec_envs import make_vec_env
from training.layers.wrappers import CanonicalFrame, HeadingActions, as_heading
from training.players.model_players import PolicyPlayer
from training.players.registry import make_player
from training.sb3.imitation import (
    IMITATION_SEED_OFFSET,
    CriticWarmup,
    _labels,
    collect,
    draw_spiral_start,
    fit,
    mean_parameters,
    policy_means,
)
from training.sb3.model_files import load_model

REPO = Path(__file__).resolve().parents[1]
CONFIG = GameConfig()
# A start with the pursuer above the corner (the canonical frame reflects it) and one below.
UPPER = ((-0.2, 0.9), (0.8, -0.5))
LOWER = ((0.9, -0.6), (-0.5, 0.7))


def _model(canonical: bool = True, heading: bool = True) -> object:
    torch.manual_seed(0)
    env = make_vec_env(
        "pursuer",
        ("corner_rush",),
        GameArgs(winnable_starts=False),
        n_envs=1,
        seed=0,
        heading_actions=heading,
        canonical_frame=canonical,
    )
    model = AlgoArgs(batch_size=32).build(env, 0, None)  # one game: a rollout of 32 steps
    model.corner_tracking = {
        "role": "pursuer",
        "algorithm": "ppo",
        "heading_actions": heading,
        "canonical_frame": canonical,
    }
    return model


@pytest.mark.parametrize("start", [UPPER, LOWER])
def test_a_label_played_through_the_training_wrappers_makes_the_teachers_move(start) -> None:
    """The label is what the learner must output so that, through the very wrappers it trains
    in (canonical frame, heading actions), the agent moves as the teacher's heading would."""
    options = {"pursuer": start[0], "evader": start[1]}
    raw = SingleAgentEnv("pursuer", CornerRushEvader(CONFIG), config=CONFIG)
    wrapped = HeadingActions(
        CanonicalFrame(SingleAgentEnv("pursuer", CornerRushEvader(CONFIG), config=CONFIG))
    )
    observation, _ = raw.reset(seed=0, options=options)
    seen, _ = wrapped.reset(seed=0, options=options)
    teacher = DominantPursuer(CONFIG, feedback=True)
    action, state, label = _labels(teacher, observation, CONFIG, heading=True, canonical=True)
    np.testing.assert_array_equal(state, seen)  # the learner's view is the wrapper's observation
    assert np.hypot(*label) == pytest.approx(1.0)
    info_raw = raw.step(as_heading(action))[4]
    info_wrapped = wrapped.step(label)[4]
    moved = np.subtract(info_raw["pursuer_position"], start[0])
    assert np.hypot(*moved) == pytest.approx(CONFIG.pursuer_speed * CONFIG.dt)
    np.testing.assert_allclose(
        info_wrapped["pursuer_position"], info_raw["pursuer_position"], atol=1e-6
    )


def test_the_fit_brings_the_policys_mean_to_the_labels() -> None:
    """On the teacher's states of three winnable starts against the plan-aware evader (where the
    teacher's heading is one smooth function of the state) the fitted mean comes within a few
    degrees of the labels; the loss it reports is that error."""
    model = _model()
    states, labels = collect(
        "pursuer",
        "analytic_feedback",
        ("plan_aware",),
        GameArgs(),
        episodes=3,
        seed=0,
        learner=None,
        heading=True,
        canonical=True,
    )
    before = np.mean(np.sum((policy_means(model, states) - labels) ** 2, axis=1))
    loss = fit(model, states, labels, epochs=150, seed=0)
    after = np.mean(np.sum((policy_means(model, states) - labels) ** 2, axis=1))
    assert after == pytest.approx(loss, rel=0.5)
    assert after < 0.05 * before


def test_dagger_rounds_follow_the_learner_and_label_with_the_teacher() -> None:
    """With a learner, the episode goes where the learner's actions take it (not the teacher's),
    and every state is labelled with the teacher's action there: replayed here step by step."""
    model = _model()
    learner = PolicyPlayer(model, CONFIG.corner_angle)
    game = GameArgs(winnable_starts=False)
    kwargs = dict(episodes=1, seed=3, heading=True, canonical=True)
    states, labels = collect(
        "pursuer", "analytic_feedback", ("corner_rush",), game, learner=model, **kwargs
    )
    taught, _ = collect(
        "pursuer", "analytic_feedback", ("corner_rush",), game, learner=None, **kwargs
    )
    np.testing.assert_array_equal(states[0], taught[0])  # the same start
    assert not np.allclose(states[1][:2], taught[1][:2])  # then the learner's own path
    env = SingleAgentEnv("pursuer", CornerRushEvader(CONFIG), config=CONFIG)
    observation, _ = env.reset(seed=3)
    teacher = DominantPursuer(CONFIG, feedback=True)
    for k in range(min(len(states), 20)):
        _, state, label = _labels(teacher, observation, CONFIG, heading=True, canonical=True)
        np.testing.assert_array_equal(states[k], state)
        np.testing.assert_array_equal(labels[k], label)
        observation = env.step(learner.act(observation))[0]


def _imitating_pursuer(tmp_path: Path, steps: int, *extra: str) -> subprocess.CompletedProcess:
    """`train_pursuer --imitate analytic_feedback` (one DAgger round of 4 episodes) then `steps`
    steps of PPO (rollouts of 16 steps of 256 games)."""
    command = [
        sys.executable,
        "-m",
        "training.train_pursuer",
        "--imitate",
        "analytic_feedback",
        "--imitation-rounds",
        "1",
        "--imitation-episodes",
        "4",
        "--imitation-epochs",
        "150",
        "--imitation-log-std",
        "-1.5",
        "--evader",
        "plan_aware",
        "--total-timesteps",
        str(steps),
        "--n-steps",
        "16",
        "--batch-size",
        "32",
        "--eval-every",
        "0",
        "--no-value-shaping",
        "--no-progress-bar",
        "--runs-dir",
        str(tmp_path),
        *extra,
    ]
    return subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=600)


def test_train_pursuer_imitates_and_saves_the_imitated_policy(tmp_path: Path) -> None:
    """`--imitate` runs cloning and DAgger before PPO (none here: --total-timesteps 0); the
    imitated policy is saved, loads through the safe loader and is closer to the teacher than a
    fresh network."""
    done = _imitating_pursuer(tmp_path, 0)
    assert done.returncode == 0, done.stderr
    assert "imitation round 1 (learner plays)" in done.stdout
    assert "imitation only" in done.stdout
    (saved,) = tmp_path.glob("*/checkpoints/ppo_imitation.zip")
    imitated = load_model(saved)
    (final,) = tmp_path.glob("*/model.zip")
    final_policy = load_model(final).policy
    for a, b in zip(mean_parameters(imitated.policy), mean_parameters(final_policy), strict=True):
        assert torch.equal(a, b)  # no reinforcement learning after it
    # With no reinforcement learning the action noise is left as it was: the saved policy is
    # the imitated one, bit for bit.
    for log_std in (imitated.policy.log_std, final_policy.log_std):
        assert torch.equal(log_std, torch.zeros_like(log_std))
    # The states of the cloning round (seeded apart from training's, as `imitate` does).
    states, labels = collect(
        "pursuer",
        "analytic_feedback",
        ("plan_aware",),
        GameArgs(),
        episodes=4,
        seed=IMITATION_SEED_OFFSET,
        learner=None,
        heading=True,
        canonical=True,
    )
    error = np.mean(np.sum((policy_means(imitated, states) - labels) ** 2, axis=1))
    fresh = np.mean(np.sum((policy_means(_model(), states) - labels) ** 2, axis=1))
    assert error < 0.5 * fresh


@pytest.mark.slow
def test_reinforcement_learning_after_imitation_starts_with_the_noise_and_the_critic_warmup(
    tmp_path: Path,
) -> None:
    """After imitation, PPO starts from --imitation-log-std; with a critic warm-up longer than the
    run, PPO's rollout moves the value network only: the saved actor is the imitated one and its
    noise exactly the one given."""
    done = _imitating_pursuer(tmp_path, 4096, "--imitation-critic-steps", "8192")
    assert done.returncode == 0, done.stderr
    imitated = load_model(next(tmp_path.glob("*/checkpoints/ppo_imitation.zip"))).policy
    final = load_model(next(tmp_path.glob("*/model.zip"))).policy
    for a, b in zip(mean_parameters(imitated), mean_parameters(final), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(final.log_std, torch.full_like(final.log_std, -1.5))
    critic = zip(imitated.value_net.parameters(), final.value_net.parameters(), strict=True)
    assert any(not torch.equal(a, b) for a, b in critic)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--imitate", "plan_aware"], "imitate: pursuer must be one of"),
        (["--imitate", "analytic_feedback", "--algorithm", "sac"], "fits a policy of ppo, not sac"),
        (["--imitate", "analytic_feedback", "--imitation-epochs", "0"], "imitation_epochs must"),
        (["--imitation-critic-steps", "-1"], "imitation_critic_steps must be a whole number >= 0"),
        (["--imitation-log-std", "3"], "imitation_log_std must lie in [-10, 2]"),
    ],
)
def test_imitation_options_out_of_range_are_refused_in_one_line(
    extra: list[str], message: str, tmp_path: Path
) -> None:
    command = [sys.executable, "-m", "training.train_pursuer", "--runs-dir", str(tmp_path), *extra]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def _parameters(parameters: list[torch.Tensor]) -> list[torch.Tensor]:
    return [p.detach().clone() for p in parameters]


@pytest.mark.parametrize("rollouts", [2, 3])
def test_critic_warmup_trains_the_value_network_alone_then_both(rollouts: int) -> None:
    """With a warm-up of two rollouts, PPO's updates on them leave the actor (its mean and its
    action noise) exactly as it was and move the value network; a third rollout, past the
    warm-up, moves the actor too. Every parameter is trainable again afterwards."""
    model = _model()  # one game, rollouts of 32 steps
    policy = model.policy
    actor = [*mean_parameters(policy), policy.log_std]
    critic = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    actor_before, critic_before = _parameters(actor), _parameters(critic)
    model.learn(total_timesteps=32 * rollouts, callback=CriticWarmup(64))
    actor_moved = [not torch.equal(a, b) for a, b in zip(actor, actor_before, strict=True)]
    assert any(not torch.equal(a, b) for a, b in zip(critic, critic_before, strict=True))
    if rollouts == 2:
        assert not any(actor_moved)
    else:
        assert all(actor_moved[:-1])  # every layer of the mean (log_std may sit still)
    assert all(p.requires_grad for p in policy.parameters())


def test_spiral_starts_ride_a_spiral_and_only_their_share_replaces_the_envs_starts() -> None:
    """`draw_spiral_start` gives winnable starts whose optimal pursuit rides a spiral (checked
    with the planner and the winnable rule directly); with a share of 0 every episode starts
    where the env's winnable-start wrapper puts it."""
    game = GameArgs()
    config, rule = game.config(), game.start_rule()
    rng = np.random.default_rng(5)
    for _ in range(2):
        pursuer, evader = draw_spiral_start(rng, config, rule)
        plan = plan_pursuit(pursuer, evader)
        assert "C" in plan.word and not plan.pursuer_wins
        accept, _ = winnable(np.array([pursuer]), evader, config, rule)
        assert accept[0]
    kwargs = dict(learner=None, heading=True, canonical=False, episodes=2, seed=7)
    states, _ = collect("pursuer", "analytic_feedback", ("plan_aware",), game, **kwargs)
    env = SingleAgentEnv(
        "pursuer", CornerRushEvader(CONFIG), config=CONFIG, starts=WinnableStarts("evader", rule)
    )
    first, _ = env.reset(seed=7)
    np.testing.assert_array_equal(states[0], first)


DRAW = GameDraw(corner_angle=(0.5, 2.5), evader_speed=(0.3, 1.3))


def _drawn_game(state: np.ndarray) -> GameConfig:
    """The game whose parameters end `state` (`training.layers.game_randomisation`'s table), read
    back."""
    cos, sin, ratio = (float(x) for x in state[-3:])
    return GameConfig(corner_angle=math.atan2(sin, cos), evader_speed=ratio * CONFIG.pursuer_speed)


def _teacher_on_drawn_games(episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The plan-aware teacher's states and headings on `episodes` games drawn from DRAW."""
    return collect(
        "evader",
        "plan_aware",
        ("analytic",),
        GameArgs(),
        episodes=episodes,
        seed=seed,
        learner=None,
        heading=True,
        canonical=False,
        game_draw=DRAW,
    )


def test_on_drawn_games_every_episode_is_its_own_game_labelled_by_its_own_teacher() -> None:
    """With a game draw, each episode's states end with its game's parameters (a new game per
    episode, within the ranges), and every label is the heading of a teacher made for that game
    (read back from the parameters), not for the base game."""
    states, labels = _teacher_on_drawn_games(episodes=3, seed=11)
    assert states.shape[1] == 13
    games = np.unique(states[:, -3:], axis=0)
    assert len(games) == 3
    angles = np.arctan2(games[:, 1], games[:, 0])
    assert np.all((angles >= 0.5 - 1e-6) & (angles <= 2.5 + 1e-6))
    assert np.all((games[:, 2] >= 0.3 - 1e-6) & (games[:, 2] <= 1.3 + 1e-6))
    base_differs = 0
    for state, label in zip(states[::7], labels[::7], strict=True):
        game = _drawn_game(state)
        teacher = make_player("plan_aware", "evader", game, 0)
        np.testing.assert_allclose(label, as_heading(teacher.act(state[:10])), atol=1e-5)
        base = as_heading(make_player("plan_aware", "evader", CONFIG, 0).act(state[:10]))
        base_differs += not np.allclose(label, base, atol=1e-3)
    assert base_differs > 0  # the base game's teacher would have labelled otherwise


def test_imitation_on_drawn_games_gets_closer_to_the_teacher_in_every_game(
    tmp_path: Path,
) -> None:
    """`train_evader --imitate plan_aware` with game ranges: the saved policy sees the game's
    parameters, and on fresh drawn games it is nearer the teacher's headings than a new one."""
    command = [
        sys.executable, "-m", "training.train_evader", "--imitate", "plan_aware",
        "--imitation-rounds", "1", "--imitation-episodes", "6", "--imitation-epochs", "60",
        "--corner-angle-range", "0.5", "2.5", "--evader-speed-range", "0.3", "1.3",
        "--vec-env", "dummy", "--total-timesteps", "0", "--eval-every", "0",
        "--no-progress-bar", "--runs-dir", str(tmp_path),
    ]  # fmt: skip
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    imitated = load_model(next(tmp_path.glob("*/model.zip")))
    assert imitated.observation_space.shape == (13,)
    states, labels = _teacher_on_drawn_games(episodes=4, seed=99)
    error = np.mean(np.sum((policy_means(imitated, states) - labels) ** 2, axis=1))
    torch.manual_seed(0)
    fresh = load_model(next(tmp_path.glob("*/model.zip")))
    for p in mean_parameters(fresh.policy):
        torch.nn.init.normal_(p, std=0.1)
    before = np.mean(np.sum((policy_means(fresh, states) - labels) ** 2, axis=1))
    assert error < 0.5 * before


def test_spiral_starts_are_refused_where_games_are_drawn(tmp_path: Path) -> None:
    command = [
        sys.executable, "-m", "training.train_evader", "--imitate", "plan_aware",
        "--imitation-spiral-share", "0.3", "--corner-angle-range", "0.5", "2.5",
        "--vec-env", "dummy", "--runs-dir", str(tmp_path),
    ]  # fmt: skip
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert "imitation_spiral_share draws its starts in one game" in done.stderr
    assert not any(tmp_path.iterdir())
