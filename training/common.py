"""What every training script shares: players by name, opponent pools, vectorised envs, run folders.

Players are named by a *spec*, one string:

| spec                | role    | player                                                        |
|---------------------|---------|---------------------------------------------------------------|
| `analytic`          | pursuer | `DominantPursuer`, open loop (the paper's form)               |
| `analytic_feedback` | pursuer | `DominantPursuer(feedback=True)`, re-plans every step         |
| `star_seeking`      | pursuer | `corner_env.StarSeekingPursuer`                               |
| `plan_aware`        | evader  | `PlanAwareEvader`, the worst case for the open-loop pursuer   |
| `shadow_seeking`    | evader  | `ShadowSeekingEvader`                                         |
| `corner_rush`       | evader  | `corner_env.CornerRushEvader`                                 |
| `random`            | evader  | `RandomEvader` (seeded)                                       |
| a path to a `.zip`  | either  | a saved stable-baselines3 model, acting deterministically     |
| a `.rllib.json`     | either  | an exported RLlib module (`training.rllib_players`), the same |

A learned model saved by these scripts carries a `corner_tracking` attribute (SB3 saves and restores
a model's public attributes): its role, its algorithm and whether its actions are headings.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated, Any, Literal

import gymnasium
import numpy as np
import tyro
from numpy.typing import ArrayLike

from corner_env import (
    CornerRushEvader,
    GameConfig,
    SingleAgentEnv,
    StarSeekingPursuer,
    draw_positions,
)
from corner_env.geometry import polar_angle, reflect_across_bisector
from policies import (
    DominantPursuer,
    PlanAwareEvader,
    RandomEvader,
    ShadowSeekingEvader,
    plan_pursuit,
    tracking_time,
)
from training.model_io import (
    Algorithm,
    algorithm_class,
    load_model,
    model_algorithm,
    model_metadata,
    read_model_data,
)

Role = Literal["pursuer", "evader"]
Terminal = Literal["bar", "corner"]
WINNABLE_TERMINALS: tuple[Terminal, ...] = ("bar", "corner")  # how the evader's wins end
VecEnvKind = Literal["dummy", "subproc", "batched"]
RLLIB_SUFFIX = ".rllib.json"  # an exported RLlib module's spec (`training.rllib_players`)

PURSUER_SPECS: dict[str, Callable[[GameConfig, int], Any]] = {
    "analytic": lambda config, seed: DominantPursuer(config),
    "analytic_feedback": lambda config, seed: DominantPursuer(config, feedback=True),
    "star_seeking": lambda config, seed: StarSeekingPursuer(config),
}
EVADER_SPECS: dict[str, Callable[[GameConfig, int], Any]] = {
    "plan_aware": lambda config, seed: PlanAwareEvader(config),
    "shadow_seeking": lambda config, seed: ShadowSeekingEvader(config),
    "corner_rush": lambda config, seed: CornerRushEvader(config),
    "random": lambda config, seed: RandomEvader(config, seed=seed),
}
# The scripted evaders a pursuer is judged against (its worst ratio is taken over these).
EVADER_SUITE: tuple[str, ...] = tuple(EVADER_SPECS)

# Pursuer starts tried at once against one evader start by `WinnableStarts` (the planner is
# vectorised over pursuer starts, so a batch costs little more than one start).
START_BATCH = 64
MAX_START_BATCHES = 1000  # batches tried before `WinnableStarts` gives up
# Steps of the evader's travel by which a winnable start must be won (see `WinnableRule`).
MARGIN_STEPS = 2
# Least t_f* of a winnable start, seconds: 20 steps of the default dt, so that the step by which a
# discrete game ends late is at most 5 % of the ratio T / t_f* (see `WinnableRule`).
MIN_VALUE = 1.0


def other_role(role: Role) -> Role:
    """The opponent's role."""
    return "evader" if role == "pursuer" else "pursuer"


def check_terminals(terminals: Sequence[str]) -> tuple[Terminal, ...]:
    """`terminals` as a tuple, or ValueError unless it is a non-empty subset of bar, corner."""
    if not terminals or any(t not in WINNABLE_TERMINALS for t in terminals):
        raise ValueError(
            f"winnable_terminals must be one or more of {WINNABLE_TERMINALS}, got {terminals!r}"
        )
    return tuple(terminals)  # type: ignore[return-value]


def check_role(role: str) -> Role:
    """`role` itself, or ValueError unless it is 'pursuer' or 'evader'."""
    if role not in ("pursuer", "evader"):
        raise ValueError(f"role must be 'pursuer' or 'evader', got {role!r}")
    return role  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------
# Game parameters on the command line


@dataclass(frozen=True)
class GameArgs(GameConfig):
    """The game's parameters (`corner_env.GameConfig`'s own fields, validated the same way) and
    the start distribution."""

    winnable_starts: bool = True
    """Draw only random starts the evader wins (t_f* of at least --winnable-min-value and below
    the horizon, by the margin --winnable-margin): the env's start distribution conditioned on
    that. On by default: from most of the env's starts the pursuer reaches S* whatever happens,
    and on those no ratio to t_f* exists to learn or to measure (--no-winnable-starts for them)."""
    winnable_terminals: tuple[Terminal, ...] = ("bar", "corner")
    """With --winnable-starts, only starts whose optimal play ends this way: bar (the evader
    crosses the final bar, where t_f* is tight) or corner (it reaches the corner first)."""

    winnable_margin: int = MARGIN_STEPS
    """With --winnable-starts, only starts the evader still wins when it starts this many steps
    of its own travel (evader_speed * dt each) farther from the corner: this drops the near-ties
    that the game's discrete time decides either way (0 keeps them)."""
    winnable_min_value: float = MIN_VALUE
    """With --winnable-starts, only starts with t_f* of at least this many seconds (>= 0, below
    the horizon): where t_f* is a step or two, the step at which the env sees the escape is most
    of T, and ratios T / t_f* run into the hundreds (0 keeps those starts)."""

    def config(self) -> GameConfig:
        """The game's `GameConfig` (the fields were validated when these arguments were made)."""
        config = GameConfig(**{f.name: getattr(self, f.name) for f in fields(GameConfig)})
        rule = self._rule()  # its own fields are validated whether or not it is used
        if self.winnable_starts:  # the rule against this game only where it draws the starts
            rule.check_game(config)
        return config

    def _rule(self) -> WinnableRule:
        return WinnableRule(self.winnable_terminals, self.winnable_margin, self.winnable_min_value)

    def start_rule(self) -> WinnableRule | None:
        """The rule random starts are drawn by, or None for the env's own starts."""
        return self._rule() if self.winnable_starts else None


@dataclass(frozen=True)
class WinnableRule:
    """Which random starts count as ones the evader can win (see `draw_winnable_start`)."""

    terminals: tuple[Terminal, ...] = WINNABLE_TERMINALS
    """How the evader's optimal win ends: at the bar, or by the corner escape."""
    margin_steps: int = MARGIN_STEPS
    """Steps of the evader's travel it could lose at the start and still win."""
    min_value: float = MIN_VALUE
    """Least t_f* of the start, seconds."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "terminals", check_terminals(self.terminals))
        steps = self.margin_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ValueError(f"winnable_margin must be a whole number of steps >= 0, got {steps!r}")
        value = self.min_value
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0.0:
            raise ValueError(f"winnable_min_value must be a number of seconds >= 0, got {value!r}")
        object.__setattr__(self, "min_value", float(value))

    def check_game(self, config: GameConfig) -> None:
        """ValueError unless some start of `config`'s game could pass: t_f* must stay below the
        horizon, so the least value must too."""
        if not self.min_value < config.horizon:
            raise ValueError(
                f"winnable_min_value must be below the horizon of {config.horizon} s, "
                f"got {self.min_value}"
            )


# --------------------------------------------------------------------------------------------
# Saved models as players


def as_heading(action: ArrayLike) -> np.ndarray:
    """`action` scaled to unit length (zero stays zero): full speed in the commanded direction."""
    a = np.asarray(action, dtype=np.float32)
    n = float(np.hypot(a[0], a[1]))
    return a / n if n > 0.0 else a


def to_canonical(observation: ArrayLike, corner_angle: float) -> tuple[np.ndarray, bool]:
    """The observation in the canonical frame, and whether it had to be reflected for that.

    The planner's reduction (`policies.planner`, step 1): a game whose pursuer is in the upper
    component of free space (polar angle > corner_angle) is the mirror image, across S*'s
    bisector, of one whose pursuer is in the lower component. Its four positions are reflected;
    the time and the line of sight stay. Reflect the action chosen there back with
    `reflect_across_bisector` (a reflection is its own inverse).
    """
    obs = np.asarray(observation, dtype=np.float32)
    if float(polar_angle(obs[0], obs[1], corner_angle)) <= corner_angle:
        return obs, False
    mirrored = obs.copy()
    mirrored[:8] = reflect_across_bisector(obs[:8].reshape(4, 2), corner_angle).reshape(8)
    return mirrored, True


class PolicyPlayer:
    """A live SB3 model as a player: `act(observation)` is its deterministic action.

    How the model acts is read from its `corner_tracking` attribute (set by `training.loop` and
    saved with it): heading actions are scaled to top speed, and a model trained in the canonical
    frame (`CanonicalFrame`) gets the observation brought there and its action reflected back,
    which needs the game's `corner_angle`.
    """

    def __init__(self, model: Any, corner_angle: float | None = None) -> None:
        self._corner_angle = corner_angle
        self._model = None
        self._heading = self._canonical = False
        if model is not None:
            self._adopt(model)

    def _adopt(self, model: Any) -> None:
        meta = getattr(model, "corner_tracking", None) or {}
        canonical = bool(meta.get("canonical_frame", False))
        if canonical and self._corner_angle is None:
            raise ValueError(
                f"{self._name()} plays in the canonical frame: give the game's corner_angle"
            )
        self._model = model
        self._heading = bool(meta.get("heading_actions", False))
        self._canonical = canonical

    def _name(self) -> str:
        return "the model"

    def reset(self) -> None:
        """Nothing to forget: the policy is a function of the observation."""

    def act(self, observation: ArrayLike) -> np.ndarray:
        observation = np.asarray(observation, np.float32)
        mirrored = False
        if self._canonical:
            observation, mirrored = to_canonical(observation, self._corner_angle)
        action, _ = self._model.predict(observation, deterministic=True)
        action = as_heading(action) if self._heading else np.asarray(action, np.float32)
        if mirrored:
            action = reflect_across_bisector(action, self._corner_angle).astype(np.float32)
        return action

    def __call__(self, observation: ArrayLike) -> np.ndarray:
        return self.act(observation)


class ModelPlayer(PolicyPlayer):
    """A saved SB3 model as a player: `act(observation)` is its deterministic action.

    The model loads on first use, so that a player handed to a subprocess env is pickled as a path.
    """

    def __init__(
        self, path: str | Path, role: Role | None = None, corner_angle: float | None = None
    ) -> None:
        self.path = Path(path)
        # Fail now, not in a subprocess, when the file is no model or another role's.
        model_algorithm(self.path)
        saved_role = model_metadata(read_model_data(self.path)).get("role")
        if role is not None and saved_role is not None and saved_role != role:
            raise ValueError(
                f"{str(self.path)!r} was trained as the {saved_role}, not as the {role}"
            )
        self.role = role
        super().__init__(None, corner_angle)

    def _load(self) -> None:
        self._adopt(load_model(self.path))

    def _name(self) -> str:
        return repr(str(self.path))

    def act(self, observation: ArrayLike) -> np.ndarray:
        if self._model is None:
            self._load()
        return super().act(observation)

    def __getstate__(self) -> dict[str, Any]:
        # Subprocess envs get the path only; each loads its own copy of the network.
        return {**self.__dict__, "_model": None}


def is_model_spec(spec: str) -> bool:
    """Whether `spec` names a saved model (a path ending in .zip) rather than a scripted player."""
    return spec.endswith(".zip")


def is_rllib_spec(spec: str) -> bool:
    """Whether `spec` names an exported RLlib module (a path ending in .rllib.json)."""
    return spec.endswith(RLLIB_SUFFIX)


def check_spec(spec: str, role: Role) -> str:
    """`spec` itself, or ValueError saying which names a `role` player may have."""
    names = PURSUER_SPECS if role == "pursuer" else EVADER_SPECS
    if spec in names:
        return spec
    if is_model_spec(spec):
        ModelPlayer(spec, role)
        # The whole model, so that a file that cannot load fails here, before anything is written.
        load_model(spec)
        return spec
    if is_rllib_spec(spec):
        from training.rllib_players import RLlibPlayer  # torch is imported only where needed

        RLlibPlayer(spec, role)  # reads and checks the whole export, weights-only
        return spec
    raise ValueError(
        f"{role} must be one of {sorted(names)}, a path to a saved model (.zip) or an exported "
        f"RLlib module ({RLLIB_SUFFIX}), got {spec!r}"
    )


def make_player(spec: str, role: Role, config: GameConfig, seed: int = 0) -> Any:
    """The player named by `spec` (see the module docstring) playing `role` in `config`'s game."""
    check_spec(spec, role)
    if is_model_spec(spec):
        return ModelPlayer(spec, role, config.corner_angle)
    if is_rllib_spec(spec):
        from training.rllib_players import RLlibPlayer

        return RLlibPlayer(spec, role)
    names = PURSUER_SPECS if role == "pursuer" else EVADER_SPECS
    return names[spec](config, seed)


class OpponentPool:
    """Several opponents, one drawn (uniformly, from its own generator) at every episode's start."""

    def __init__(self, specs: Sequence[str], role: Role, config: GameConfig, seed: int = 0) -> None:
        if not specs:
            raise ValueError("an opponent pool needs at least one opponent")
        self.specs = tuple(specs)
        self.players = [make_player(s, role, config, seed + k) for k, s in enumerate(self.specs)]
        self._rng = np.random.default_rng(seed)
        self.current = 0

    def reset(self) -> None:
        """Draw the opponent of the coming episode and reset it."""
        self.current = int(self._rng.integers(len(self.players)))
        reset = getattr(self.players[self.current], "reset", None)
        if callable(reset):
            reset()

    def act(self, observation: ArrayLike) -> np.ndarray:
        return np.asarray(self.players[self.current].act(observation), np.float32)


# --------------------------------------------------------------------------------------------
# Starts the evader can win


def winnable(
    pursuers: ArrayLike, evader: tuple[float, float], config: GameConfig, rule: WinnableRule
) -> tuple[np.ndarray, np.ndarray]:
    """Which of the pursuer starts (shape (n, 2)) make a winnable start with `evader` by `rule`
    (see `draw_winnable_start`), and their t_f*."""
    game = dict(
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    value = tracking_time(pursuers, evader, **game)
    t = value.tracking_time
    accept = (t > 0.0) & (t >= rule.min_value) & (t < config.horizon)
    accept &= np.isin(value.terminal, list(rule.terminals))
    if rule.margin_steps and accept.any():
        back = 1.0 + rule.margin_steps * config.evader_speed * config.dt / math.hypot(*evader)
        farther = (evader[0] * back, evader[1] * back)
        accept &= ~tracking_time(pursuers, farther, **game).pursuer_wins
    return accept, t


def draw_winnable_start(
    rng: np.random.Generator, config: GameConfig, rule: WinnableRule | None = None
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """A random (pursuer, evader, t_f*) with 0 < t_f* < horizon, t_f* >= `rule.min_value`, the
    planner's terminal in `rule.terminals`; and the evader still wins from `rule.margin_steps`
    steps of its travel farther out along its ray from the corner.

    Why the margin: the planner's game is played in continuous time, the env's in steps of dt.
    Where the pursuer would reach S* (or the corner) within a step of the evader's escape, the
    discrete game can go either way, and no evader's ratio T / t_f* would mean much there.
    Why the least value: the env sees an escape at the end of the step it happens in, so even the
    best evader's T exceeds t_f* by up to dt; at t_f* = dt that alone doubles the ratio.

    Exact rejection sampling of the env's start distribution would plan one pair at a time (about
    2 ms each, 9 tries per accepted start); instead one evader start is paired with a batch of
    pursuer starts, planned at once, and one of the accepted pairs is returned at random. The
    planner's t_f* = 0 ("hidden") marks pairs out of sight, which the env would not draw either.
    """
    rule = rule if rule is not None else WinnableRule()
    rule.check_game(config)
    for _ in range(MAX_START_BATCHES):
        alpha = config.corner_angle
        evaders = draw_positions(rng, alpha, config.evader_distance, 1, outside_star=False)
        pursuers = draw_positions(rng, alpha, config.pursuer_distance, START_BATCH, True)
        if len(evaders) == 0 or len(pursuers) == 0:
            continue
        evader = (float(evaders[0, 0]), float(evaders[0, 1]))
        accept, t = winnable(pursuers, evader, config, rule)
        ok = np.flatnonzero(accept)
        if ok.size:
            k = int(rng.choice(ok))
            return (float(pursuers[k, 0]), float(pursuers[k, 1])), evader, float(t[k])
    raise ValueError(
        f"no start the evader wins found in {MAX_START_BATCHES * START_BATCH} draws: with these "
        f"speeds and distances the pursuer may win from everywhere; turn winnable_starts off"
    )


class WinnableStarts(gymnasium.Wrapper):
    """Starts every episode from `draw_winnable_start`, drawn from the wrapper's own generator
    (seeded by `reset(seed=...)`); starts given in `reset(options=...)` are used as they are."""

    def __init__(self, env: SingleAgentEnv, rule: WinnableRule | None = None) -> None:
        super().__init__(env)
        self.rule = rule if rule is not None else WinnableRule()
        self._rng = np.random.default_rng()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if options and ("pursuer" in options or "evader" in options):
            return self.env.reset(seed=seed, options=options)
        while True:
            pursuer, evader, _ = draw_winnable_start(
                self._rng, self.env.unwrapped.config, self.rule
            )
            try:
                return self.env.reset(
                    seed=seed, options={**(options or {}), "pursuer": pursuer, "evader": evader}
                )
            except ValueError:
                # The env's sight test, which allows a tolerance, disagreed with the planner's on
                # a grazing line of sight: draw again.
                continue


class HeadingActions(gymnasium.ActionWrapper):
    """The learner picks a heading; the agent always moves at top speed (`as_heading`).

    The evader's optimal play is always at top speed (it runs straight to the final bar or to the
    corner), so this removes speeds below the top one from what it must learn to avoid.
    """

    def action(self, action: ArrayLike) -> np.ndarray:
        return as_heading(action)


class CanonicalFrame(gymnasium.Wrapper):
    """The learner plays every game in the canonical frame (`to_canonical`): where the pursuer is
    in the upper component the learner sees the reflected game and its action is reflected back.

    One policy then covers both mirror-image halves of the starts, as the planner does, instead
    of learning each half on its own (a PPO pursuer without this failed mostly on upper starts).
    Reflected positions can leave the observation's box of half-width 1 (the box is not symmetric
    about a bisector other than pi/4's), so its position bounds widen to sqrt(2).
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.corner_angle = env.unwrapped.config.corner_angle
        low, high = env.observation_space.low.copy(), env.observation_space.high.copy()
        low[:8], high[:8] = -math.sqrt(2.0), math.sqrt(2.0)
        self.observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self._mirrored = False

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        observation, self._mirrored = to_canonical(observation, self.corner_angle)
        return observation, info

    def step(self, action: ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._mirrored:
            action = reflect_across_bisector(action, self.corner_angle).astype(np.float32)
        observation, reward, terminated, truncated, info = self.env.step(action)
        observation, self._mirrored = to_canonical(observation, self.corner_angle)
        return observation, reward, terminated, truncated, info


class ValueShaping(gymnasium.Wrapper):
    """Potential-based reward shaping (Ng, Harada & Russell, 1999) with the game's value.

    The potential is V(s) = min(t_f*(p, e), H - t): the tracking time the pursuer can still
    guarantee from the current positions (the planner's value, capped by the time left), 0 once
    sight is lost. Each step adds F = gamma V(s') - V(s) to the pursuer's reward, or its negative
    to the evader's, with V = 0 after a termination. Shaping of this form leaves the optimal
    policies unchanged; what it adds is a dense signal: without it an evader that has not yet
    found an escape sees the same return (-H) in every episode, since the pursuer reaches S*.
    It costs one plan per step (about 2 ms).
    """

    def __init__(self, env: gymnasium.Env, role: Role, gamma: float) -> None:
        super().__init__(env)
        self.sign = 1.0 if check_role(role) == "pursuer" else -1.0
        self.gamma = gamma
        self.config: GameConfig = env.unwrapped.config
        self._potential = 0.0

    def value(self, info: dict[str, Any]) -> float:
        """V(s) from an info dict of the game (positions, time, line of sight)."""
        if not info["los"]:
            return 0.0
        c = self.config
        plan = plan_pursuit(
            info["pursuer_position"],
            info["evader_position"],
            corner_angle=c.corner_angle,
            pursuer_speed=c.pursuer_speed,
            evader_speed=c.evader_speed,
        )
        return min(plan.tracking_time, c.horizon - info["time"])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self._potential = self.value(info)
        return observation, info

    def step(self, action: ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        potential = 0.0 if terminated else self.value(info)
        shaping = self.gamma * potential - self._potential
        self._potential = potential
        return observation, float(reward) + self.sign * shaping, terminated, truncated, info


# --------------------------------------------------------------------------------------------
# Vectorised environments


def make_env_factory(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    seed: int,
    *,
    heading_actions: bool,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
) -> Callable[[], gymnasium.Env]:
    """A picklable factory of one monitored training env (rank given by `seed`); with
    `shaping_gamma`, its rewards are shaped by `ValueShaping` (Monitor records the unshaped)."""
    parent = os.getpid()

    def factory() -> gymnasium.Env:
        from stable_baselines3.common.monitor import Monitor

        if os.getpid() != parent:
            # A SubprocVecEnv worker: Ctrl-C is for the trainer, which saves a checkpoint and
            # then closes the workers; and one torch thread each, the machine has few cores.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            import torch

            torch.set_num_threads(1)
        config = game.config()
        pool = OpponentPool(opponents, other_role(role), config, seed)
        env: gymnasium.Env = SingleAgentEnv(role, pool, config=config)
        rule = game.start_rule()
        if rule is not None:
            env = WinnableStarts(env, rule)
        if canonical_frame:
            env = CanonicalFrame(env)
        if heading_actions:
            env = HeadingActions(env)
        env = Monitor(env)
        if shaping_gamma is not None:
            env = ValueShaping(env, role, shaping_gamma)
        return env

    return factory


def _start_forkserver_deaf_to_ctrl_c() -> None:
    """Start multiprocessing's forkserver, unless it runs already, with Ctrl-C ignored, so that
    it and every worker it forks ignore it from birth: the trainer alone handles a Ctrl-C. (A
    worker's own `signal()` call comes after its imports, and a Ctrl-C to the terminal's process
    group during them printed a traceback per worker.) An ignored signal stays ignored through
    fork and exec, and the forkserver hands its workers the handlers it started with. The cost:
    a Ctrl-C in the few milliseconds of the fork and exec is lost (blocking it instead would not
    do: numpy's BLAS thread would take it)."""
    import threading
    from multiprocessing import forkserver

    if threading.current_thread() is not threading.main_thread():
        return  # signal() works in the main thread only; the workers' own call stays
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def make_vec_env(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    n_envs: int,
    seed: int,
    vec_env: VecEnvKind = "dummy",
    heading_actions: bool = False,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
) -> Any:
    """`n_envs` copies of the single-agent game for `role`, seeded seed, seed + 1, ...

    Each copy has its own opponent pool (seeded like the copy). `vec_env` is "dummy" (all in this
    process) or "subproc" (one process each); see benchmarks/bench_training.py for which is faster.
    "batched" plays the n_envs games in the batched engine instead (`make_batched_vec_env`).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs must be a whole number >= 1, got {n_envs}")
    if vec_env == "batched":
        return make_batched_vec_env(
            role,
            opponents,
            game,
            n_games=n_envs,
            seed=seed,
            heading_actions=heading_actions,
            canonical_frame=canonical_frame,
            shaping_gamma=shaping_gamma,
        )
    factories = [
        make_env_factory(
            role,
            opponents,
            game,
            seed + rank,
            heading_actions=heading_actions,
            canonical_frame=canonical_frame,
            shaping_gamma=shaping_gamma,
        )
        for rank in range(n_envs)
    ]
    if vec_env == "subproc":
        _start_forkserver_deaf_to_ctrl_c()
        venv = SubprocVecEnv(factories, start_method="forkserver")
    elif vec_env == "dummy":
        venv = DummyVecEnv(factories)
    else:
        raise ValueError(f"vec_env must be 'dummy', 'subproc' or 'batched', got {vec_env!r}")
    venv.seed(seed)
    return venv


def batched_player(spec: str, role: Role, config: GameConfig, n_games: int, seed: int) -> Any:
    """The player named by `spec` in `n_games` games at once (`corner_env.vector`'s opponents):
    its batched twin where `policies.batched_players` has one, else one `make_player` per game.
    Game g's random evader is seeded seed + g, as env g's of `make_vec_env`."""
    from corner_env.vector import PerGamePlayers
    from policies import batched_players

    check_spec(spec, role)
    twins = {
        "analytic": batched_players.BatchedDominantPursuer,
        "plan_aware": batched_players.BatchedPlanAwareEvader,
        "corner_rush": batched_players.BatchedCornerRushEvader,
    }
    if spec in twins:
        return twins[spec](config, n_games)
    if spec == "random":
        return batched_players.BatchedRandomEvader(config, n_games, seeds=seed + np.arange(n_games))
    return PerGamePlayers(lambda: make_player(spec, role, config, seed), n_games)


def make_batched_vec_env(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    n_games: int,
    seed: int,
    heading_actions: bool = False,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
) -> Any:
    """`n_games` games for `role` in the batched engine, as one SB3 VecEnv (`RoleVecEnv` under
    `VecMonitor`), against one opponent spec. What it cannot do yet raises ValueError naming the
    option to turn off: opponent pools, winnable starts, the canonical frame, value shaping."""
    from stable_baselines3.common.vec_env import VecMonitor

    from corner_env.vector_sb3 import RoleVecEnv, VecHeadingActions

    missing = [
        (len(opponents) != 1, f"a pool of opponents ({list(opponents)}): give one"),
        (game.start_rule() is not None, "winnable starts: pass --no-winnable-starts"),
        (canonical_frame, "the canonical frame: pass --no-canonical-frame"),
        (shaping_gamma is not None, "value shaping: pass --no-value-shaping"),
    ]
    for lacking, what in missing:
        if lacking:
            raise ValueError(f"vec_env 'batched' does not do {what}")
    config = game.config()
    opponent = batched_player(opponents[0], other_role(role), config, n_games, seed)
    venv: Any = RoleVecEnv(role, opponent, n_games=n_games, config=config, seed=seed)
    if heading_actions:
        venv = VecHeadingActions(venv)
    return VecMonitor(venv)


# --------------------------------------------------------------------------------------------
# Runs


def seed_everything(seed: int) -> None:
    """Seed Python's `random`, numpy's global generator and torch, once, at a run's start."""
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(seed)


def check_experiment(experiment: str) -> str:
    """`experiment` itself, or ValueError unless it can name a folder portably."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", experiment):
        raise ValueError(
            f"experiment must be letters, digits, '_', '.' or '-' (it names a folder), "
            f"got {experiment!r}"
        )
    return experiment


def check_creatable_dir(path: str | Path, name: str) -> None:
    """ValueError (naming the argument `name`) unless `path` is a folder one can write in, or
    could be made one; checked without making anything, so that a refused run writes nothing."""
    path = Path(path)
    nearest = path
    while not nearest.exists() and nearest != nearest.parent:
        nearest = nearest.parent
    if not nearest.is_dir():
        raise ValueError(f"{name}: cannot create {str(path)!r}: {str(nearest)!r} is not a folder")
    if not os.access(nearest, os.W_OK | os.X_OK):
        raise ValueError(f"{name}: cannot create {str(path)!r}: {str(nearest)!r} is not writable")


def new_run_dir(root: str | Path, experiment: str, seed: int) -> Path:
    """A fresh `root/<experiment>__<seed>__<UTC timestamp>/`; never one that exists already."""
    check_experiment(experiment)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    base = Path(root) / f"{experiment}__{seed}__{stamp}"
    candidate, k = base, 1
    while True:
        try:
            candidate.mkdir(parents=True, exist_ok=False)
            return candidate
        except FileExistsError:
            candidate = base.with_name(f"{base.name}-{k}")
            k += 1


def save_config(run_dir: Path, args: Any, **extra: Any) -> Path:
    """Write the run's arguments (a dataclass) and `extra` facts to `run_dir/config.json`."""
    record = {"args": asdict(args), **extra}
    path = run_dir / "config.json"
    path.write_text(json.dumps(record, indent=1, default=str))
    return path


@dataclass
class AlgoArgs:
    """Hyperparameters of the learner. PPO's are CleanRL's continuous-control defaults with a
    larger minibatch (fewer, cheaper updates on a CPU); SAC's are SB3's. Not tuned per game."""

    algorithm: Algorithm = "ppo"
    """Learning algorithm: ppo or sac."""
    learning_rate: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount factor, in (0, 1]."""
    n_steps: int = 512
    """PPO: steps per environment per rollout (x n_envs = 2048 by default)."""
    batch_size: int = 256
    """Minibatch size (PPO and SAC)."""
    n_epochs: int = 10
    """PPO: passes over each rollout."""
    ent_coef: float = 0.0
    """PPO: entropy bonus weight."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the policy and value networks."""
    corner_features: bool = True
    """Feed the networks each position's direction and distance from the corner besides the
    raw observation (`training.features.CornerFeatures`; measured: a PPO evader with them is
    better after 0.7 M steps than one without after 2 M)."""
    buffer_size: int = 200_000
    """SAC: replay buffer capacity, transitions."""
    learning_starts: int = 1000
    """SAC: transitions collected before the first update."""

    def validate(self) -> None:
        """ValueError naming the first hyperparameter out of range."""
        algorithm_class(self.algorithm)
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma}")
        for name in ("n_steps", "batch_size", "n_epochs", "buffer_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0:
            raise ValueError(f"learning_starts must be >= 0, got {self.learning_starts}")
        if self.ent_coef < 0:
            raise ValueError(f"ent_coef must be >= 0, got {self.ent_coef}")
        if not self.net_arch or min(self.net_arch) < 1:
            raise ValueError(f"net_arch must be layer widths >= 1, got {self.net_arch}")

    def policy_kwargs(self) -> dict[str, Any]:
        """The network's shape for SB3's `policy_kwargs`."""
        kwargs: dict[str, Any] = dict(net_arch=list(self.net_arch))
        if self.corner_features:
            from training.features import CornerFeatures

            kwargs["features_extractor_class"] = CornerFeatures
        return kwargs

    def build(self, env: Any, seed: int, tensorboard_log: str | None) -> Any:
        """A new model of this algorithm on `env`, on the CPU."""
        cls = algorithm_class(self.algorithm)
        common = dict(
            learning_rate=self.learning_rate,
            gamma=self.gamma,
            batch_size=self.batch_size,
            policy_kwargs=self.policy_kwargs(),
            seed=seed,
            device="cpu",
            tensorboard_log=tensorboard_log,
            verbose=0,
        )
        if self.algorithm == "ppo":
            return cls(
                "MlpPolicy",
                env,
                n_steps=self.n_steps,
                n_epochs=self.n_epochs,
                ent_coef=self.ent_coef,
                **common,
            )
        return cls(
            "MlpPolicy",
            env,
            buffer_size=self.buffer_size,
            learning_starts=self.learning_starts,
            **common,
        )


@dataclass
class RunArgs:
    """Bookkeeping shared by the training scripts."""

    total_timesteps: int = 200_000
    """Environment steps to train for in all (a resumed run counts the steps it already has),
    rounded up to whole rollouts (n_steps * n_envs for PPO, n_envs for SAC)."""
    seed: int = 0
    """Seed of everything: networks, envs' starts, opponent pools."""
    n_envs: int = 4
    """Parallel copies of the game (4 trained faster than 2 on 2 cores: the network acts on
    all copies in one batch; benchmarks/bench_training.py)."""
    vec_env: VecEnvKind = "dummy"
    """dummy (one process) or subproc (a process per env). PPO steps/s on 2 cores, 4 envs, in
    benchmarks/bench_training.py: dummy 2969 vs subproc 1792 unshaped, 944 vs 1052 with value
    shaping (one plan per step), so dummy unless the env's own work dominates. batched: the
    batched engine, n_envs games in one process (`make_batched_vec_env`: one opponent, no
    winnable starts, canonical frame or value shaping yet; PPO settings for many games, such
    as --n-steps 32 --batch-size 2048 with 256 games, in benchmarks/bench_batched.py)."""
    runs_dir: Path = Path("runs")
    """Folder under which each run gets its own folder."""
    experiment: str = ""
    """Name of the run folder's first part; '' names it after the script (evader, pursuer,
    selfplay)."""
    checkpoint_every: int = 50_000
    """Save a checkpoint every this many environment steps."""
    eval_every: int = 20_000
    """Evaluate the ratios to t_f* every this many environment steps (0: never)."""
    eval_episodes: int = 30
    """Episodes per evaluation (fixed seeded starts)."""
    resume: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """Checkpoint (.zip) to continue from, with its hyperparameters and step count; the run's
    experiment name and evaluation settings carry over where this command leaves them at their
    defaults."""
    progress_bar: bool = True
    """Show a progress bar (tqdm + rich)."""
    torch_threads: int = 1
    """Threads torch may use (small networks on 2 cores train fastest with one)."""
    heading_actions: bool = False
    """Actions are headings at top speed (`HeadingActions`); saved with the model."""
    canonical_frame: bool = False
    """The learner plays every game mirrored so that the pursuer is below the corner: the
    planner's reduction, done by `CanonicalFrame`; saved with the model."""
    value_shaping: bool = False
    """Add potential-based shaping with the game's value to the rewards (`ValueShaping`)."""

    def validate(self, role: Role | None = None) -> None:
        """ValueError naming the first argument out of range (or a --resume of another role)."""
        for name in ("total_timesteps", "n_envs", "checkpoint_every", "torch_threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        for name in ("eval_every", "eval_episodes"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be a whole number >= 0, got {getattr(self, name)}")
        if self.eval_every and not self.eval_episodes:
            raise ValueError("eval_episodes must be >= 1 when eval_every > 0")
        if self.vec_env not in ("dummy", "subproc", "batched"):
            raise ValueError(
                f"vec_env must be 'dummy', 'subproc' or 'batched', got {self.vec_env!r}"
            )
        if self.resume is not None:
            model_algorithm(self.resume)
            data = read_model_data(self.resume)
            saved_role = model_metadata(data).get("role", role)
            if saved_role != role:
                raise ValueError(
                    f"resume: {str(self.resume)!r} was trained as the {saved_role}, not the {role}"
                )
            done = int(data.get("num_timesteps", 0))
            if self.total_timesteps <= done:
                raise ValueError(
                    f"total_timesteps ({self.total_timesteps}) must exceed the {done} steps the "
                    f"resumed checkpoint already has"
                )
            # All of it: a file that cannot load, or not train on, fails before any output.
            load_model(self.resume, for_training=True)
        if self.experiment:
            check_experiment(self.experiment)
        check_creatable_dir(self.runs_dir, "runs_dir")


def pursuer_run_args() -> RunArgs:
    """A pursuer's default run options (`train_pursuer`, `self_play`): heading actions, the
    canonical frame and value shaping, the setup of the README's measured pursuer."""
    return RunArgs(heading_actions=True, value_shaping=True, canonical_frame=True)
