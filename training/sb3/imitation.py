"""Imitation of the analytic players: behaviour cloning, then DAgger, as a learner's warm start.

    python -m training.train_pursuer --imitate analytic_feedback --total-timesteps 200000

The optimum is known here, so a learner need not find it by trial and error alone. Before its
reinforcement learning, the learner's policy is fitted to a *teacher* (by default the feedback
analytic pursuer for a pursuer: its action is a function of the current positions only, which an
MLP can represent; the open-loop one's depends on a plan made from the starts):

1. behaviour cloning: the teacher plays `episodes` games against the training opponents, and the
   policy's mean action is fitted (least squares) to the teacher's action in every state seen;
2. DAgger (Ross, Gordon & Bagnell, 2011), `rounds` times: the *learner* plays `episodes` games,
   the teacher labels every state the learner visits, the labels join the data set, and the
   policy is fitted again on all of it. Cloning alone learns only the teacher's states; a learner
   that drifts off them has never been told what to do there, and DAgger's states are exactly
   those it drifts to.

States and labels are in the frame the learner plays in: with the canonical frame the state is
`to_canonical` of the observation and the teacher's action is reflected with it; with heading
actions the label is the teacher's heading (`as_heading`). The learner acts through
`training.players.model_players.PolicyPlayer`, the same code that plays it in evaluation. Only the
actor's mean is fitted (PPO only: SAC's squashed actor is another fit). The episodes are played in
one game of the training's own vector env (its start sampler and opponents, over a pymunk env).
Where training draws its games (`--corner-angle-range`, `--evader-speed-range`), so does
imitation: each episode a game drawn as `training.layers.game_randomisation.DrawnGameStarts`
draws it, a teacher for that game, and states that end with its parameters, as the learner sees
them.

The reinforcement learning that follows starts with an untrained value network, and PPO's first
advantages are then noise that moves the imitated mean away from the teacher's. `CriticWarmup`
(`--imitation-critic-steps`) trains the value network alone for a while first, the actor frozen
(the critic warm-up of Ramrakhya et al., PIRLNav, 2023; off by default, since measured it did
not help here: README); `--imitation-log-std` sets the action noise the learner explores with,
which imitation does not fit (-1 by default: PPO's initial noise, a standard deviation of 1,
undid most of the imitated evader's gain).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from corner_env import GameConfig, Role, other_role
from corner_env.geometry import reflect_across_bisector
from corner_env.pymunk_games import PymunkGames
from corner_env.vector import RoleVectorEnv
from policies import plan_pursuit
from policies.starts import BatchedWinnableStarts, WinnableRule, draw_winnable_start
from training.args import GameArgs, check_spiral_share
from training.layers.game_randomisation import (
    DrawnGameStarts,
    GameDraw,
    game_parameters,
    observe_game,
)
from training.layers.vec_envs import DrawnGameOpponents
from training.layers.wrappers import as_heading, to_canonical
from training.players.model_players import GameSeeingPlayer, PolicyPlayer
from training.players.registry import batched_pool, make_player
from training.sb3.algorithms import algorithm_entry, algorithm_of

FIT_BATCH = 512  # states per gradient step of the fit
FIT_LEARNING_RATE = 1e-3  # Adam's step size for the fit (larger than PPO's: a plain regression)
MAX_SPIRAL_DRAWS = 5000  # winnable starts drawn before `draw_spiral_start` gives up
# Seeds of imitation's episodes are drawn apart from training's and evaluation's.
IMITATION_SEED_OFFSET = 20_000


@dataclass(frozen=True)
class ImitationRound:
    """What one round added: its states, the mean squared error of the fit on all data after it,
    and how far the policy's actions were from the teacher's on the round's own states before the
    fit (for DAgger rounds: the learner's error where it actually goes)."""

    round: int
    states: int
    fit_loss: float
    error_before: float


def _labels(
    teacher: Any, observation: np.ndarray, config: GameConfig, heading: bool, canonical: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The teacher's action (world frame), the learner's view of the state, and the teacher's
    action in that view: the label."""
    action = np.asarray(teacher.act(observation), np.float32)
    state, label = np.asarray(observation, np.float32), action
    if canonical:
        state, mirrored = to_canonical(state, config.corner_angle)
        if mirrored:
            label = reflect_across_bisector(action, config.corner_angle).astype(np.float32)
    if heading:
        label = as_heading(label)
    return action, state, label


def _game_env(
    role: Role, opponents: Sequence[str], game: GameArgs, seed: int, game_draw: GameDraw | None
) -> RoleVectorEnv:
    """The env imitation plays its episodes in: one game of the training pipeline's vector env,
    a pymunk env (`PymunkGames`), with the training's start sampler and opponents (its pool
    seeded `seed`; with `game_draw`, drawn games and opponents made for each)."""
    config, rule = game.config(), game.start_rule()
    other = other_role(role)
    starts: Any = None if rule is None else BatchedWinnableStarts(config, 1, rule)
    if game_draw is None:
        opponent = batched_pool(opponents, other, config, 1, seed)
    else:
        starts = DrawnGameStarts(game_draw, config, 1, rule)
        opponent = DrawnGameOpponents(opponents, other, starts.configs, 1, seed)
    return RoleVectorEnv(
        role, opponent, n_games=1, config=config, starts=starts, engine=PymunkGames
    )


def collect(
    role: Role,
    teacher_spec: str,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    episodes: int,
    seed: int,
    learner: Any | None,
    heading: bool,
    canonical: bool,
    spiral_share: float = 0.0,
    game_draw: GameDraw | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Play `episodes` games against a pool of `opponents`, the teacher acting where `learner` (a
    PPO model) is None, else the learner's policy; every state seen, in the learner's frame, and
    the teacher's label. Episode k starts as training's game 0 would after a reset with seed
    seed + k; with winnable starts, a `spiral_share` of the episodes (at random) start where the
    optimal pursuit rides a spiral (`draw_spiral_start`).

    With `game_draw`, every episode is a game drawn as training draws it (`DrawnGameStarts`: the
    game, then its start; its opponents made for it), the teacher is made for that game, and the
    states are followed by its parameters (`observe_game`), as the learner sees them."""
    check_spiral_share(spiral_share, game_draw)
    config = game.config()
    env = _game_env(role, opponents, game, seed, game_draw)
    rule = game.start_rule()
    rng = np.random.default_rng(seed)
    teacher = make_player(teacher_spec, role, config, seed)
    player = None if learner is None else PolicyPlayer(learner, config.corner_angle)
    parameters = None
    states, labels = [], []
    for episode in range(episodes):
        options = None
        if rule is not None and rng.random() < spiral_share:
            pursuer, evader = draw_spiral_start(rng, config, rule)
            options = {"pursuer": np.array([pursuer]), "evader": np.array([evader])}
        observations, _ = env.reset(seed=seed + episode, options=options)
        observation = observations[0]
        if game_draw is not None:  # this episode's game: its teacher, its learner's view
            config = env.game.games.configs[0]
            teacher = make_player(teacher_spec, role, config, seed)
            if learner is not None:
                player = GameSeeingPlayer(PolicyPlayer(learner, config.corner_angle), config)
            parameters = game_parameters(config)
        teacher.reset()
        done = False
        while not done:
            action, state, label = _labels(teacher, observation, config, heading, canonical)
            states.append(state if parameters is None else observe_game(state, parameters))
            labels.append(label)
            if player is not None:
                action = player.act(observation)
            # The game that ends restarts at once (the vector env's autoreset): the next
            # episode's reset starts it anew.
            observations, _, terminated, truncated, _ = env.step(np.asarray(action)[None])
            observation = observations[0]
            done = bool(terminated[0] or truncated[0])
    return np.array(states), np.array(labels)


def draw_spiral_start(
    rng: np.random.Generator, config: GameConfig, rule: WinnableRule
) -> tuple[tuple[float, float], tuple[float, float]]:
    """A winnable start (`draw_winnable_start`) whose optimal pursuit rides a spiral (its word has
    a C), by rejection: a curriculum for the words that learners miss. They are about 2 % of the
    winnable starts of the default game, too few for cloning to learn the ride from."""
    for _ in range(MAX_SPIRAL_DRAWS):
        pursuer, evader, _ = draw_winnable_start(rng, config, rule)
        plan = plan_pursuit(
            pursuer,
            evader,
            corner_angle=config.corner_angle,
            pursuer_speed=config.pursuer_speed,
            evader_speed=config.evader_speed,
        )
        if "C" in plan.word:
            return pursuer, evader
    raise ValueError(
        f"no winnable start that rides a spiral in {MAX_SPIRAL_DRAWS} draws: set the spiral "
        f"share of imitation to 0 for this game"
    )


def policy_means(model: Any, states: np.ndarray) -> np.ndarray:
    """The PPO policy's mean action (before clipping) in each state."""
    policy = model.policy
    with torch.no_grad():
        x = torch.as_tensor(states, dtype=torch.float32)
        return _mean(policy, x).numpy()


def _mean(policy: Any, x: Any) -> Any:
    features = policy.extract_features(x, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def mean_parameters(policy: Any) -> list[Any]:
    """The parameters of a PPO policy's mean action: its feature extractors (shared ones once),
    the actor's layers and its action head."""
    params = [
        *policy.features_extractor.parameters(),
        *policy.pi_features_extractor.parameters(),
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
    ]
    return list({id(p): p for p in params}.values())


def fit(model: Any, states: np.ndarray, labels: np.ndarray, *, epochs: int, seed: int) -> float:
    """Fit the PPO policy's mean action to `labels` (least squares); the last epoch's mean loss."""
    policy = model.policy
    params = mean_parameters(policy)
    optimizer = torch.optim.Adam(params, lr=FIT_LEARNING_RATE)
    x = torch.as_tensor(states, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)
    generator = torch.Generator().manual_seed(seed)
    policy.set_training_mode(True)
    loss_sum = 0.0
    for _ in range(epochs):
        order = torch.randperm(len(x), generator=generator)
        loss_sum = 0.0
        for start in range(0, len(x), FIT_BATCH):
            pick = order[start : start + FIT_BATCH]
            loss = torch.mean(torch.sum((_mean(policy, x[pick]) - y[pick]) ** 2, dim=1))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_sum += float(loss.detach()) * len(pick)
        loss_sum /= len(x)
    policy.set_training_mode(False)
    return loss_sum


def imitate(
    model: Any,
    role: Role,
    teacher_spec: str,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    rounds: int,
    episodes: int,
    epochs: int,
    seed: int,
    spiral_share: float = 0.0,
    game_draw: GameDraw | None = None,
) -> list[ImitationRound]:
    """Behaviour cloning then `rounds` DAgger rounds on `model` (a PPO model whose
    `corner_tracking` metadata says how it acts), on games drawn by `game_draw` if given;
    returns what each round did."""
    algorithm = algorithm_of(model)
    if not algorithm_entry(algorithm).imitable:
        raise ValueError(f"imitation fits a Gaussian policy's mean action (PPO's), got {algorithm}")
    meta = model.corner_tracking
    heading, canonical = bool(meta["heading_actions"]), bool(meta["canonical_frame"])
    base = seed + IMITATION_SEED_OFFSET
    all_states, all_labels = [], []
    history = []
    for k in range(rounds + 1):
        states, labels = collect(
            role,
            teacher_spec,
            opponents,
            game,
            episodes=episodes,
            seed=base + k * episodes,
            learner=None if k == 0 else model,
            heading=heading,
            canonical=canonical,
            spiral_share=spiral_share,
            game_draw=game_draw,
        )
        error = float(np.mean(np.sum((policy_means(model, states) - labels) ** 2, axis=1)))
        all_states.append(states)
        all_labels.append(labels)
        loss = fit(
            model, np.concatenate(all_states), np.concatenate(all_labels), epochs=epochs, seed=base
        )
        history.append(ImitationRound(k, len(states), loss, error))
        print(
            f"imitation round {k} ({'teacher' if k == 0 else 'learner'} plays): "
            f"{len(states)} states, error before fit {error:.4f}, fit loss {loss:.5f}",
            flush=True,
        )
    return history


class CriticWarmup(BaseCallback):
    """PPO's rollouts that end within `steps` environment steps of the start of learning train
    the value network alone: the actor's parameters (`mean_parameters` and the action noise's
    log_std) are frozen, so PPO's loss moves only the critic, and Adam skips parameters without
    gradients. Every later rollout trains both, as PPO does."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps
        self._until = 0
        self._frozen: list[Any] = []

    def _on_training_start(self) -> None:
        self._until = self.model.num_timesteps + self.steps
        policy = self.model.policy
        self._frozen = [*mean_parameters(policy), policy.log_std] if self.steps else []
        for parameter in self._frozen:
            parameter.requires_grad_(False)

    def _on_rollout_end(self) -> None:
        # Called after each rollout, before the update on it.
        if self._frozen and self.model.num_timesteps > self._until:
            self._thaw()

    def _on_training_end(self) -> None:
        self._thaw()  # a run shorter than the warm-up leaves no frozen model behind

    def _thaw(self) -> None:
        for parameter in self._frozen:
            parameter.requires_grad_(True)
        self._frozen = []

    def _on_step(self) -> bool:
        return True


def set_action_noise(model: Any, log_std: float) -> None:
    """Set the PPO policy's action noise: every entry of its log standard deviation."""
    with torch.no_grad():
        model.policy.log_std.fill_(log_std)
