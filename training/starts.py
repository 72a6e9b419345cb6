"""Starts the evader can win: the rule, the sampler and the wrapper that draws them.

From most of the env's random starts the pursuer reaches S* whatever happens, and there no
ratio T / t_f* exists to learn or to measure; training and evaluation draw from the env's start
distribution conditioned on the evader winning (`WinnableRule`, `draw_winnable_start`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium
import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig, SingleAgentEnv, draw_positions
from policies import tracking_time

Terminal = Literal["bar", "corner"]


WINNABLE_TERMINALS: tuple[Terminal, ...] = ("bar", "corner")  # how the evader's wins end


# Pursuer starts tried at once against one evader start by `WinnableStarts` (the planner is
# vectorised over pursuer starts, so a batch costs little more than one start).
START_BATCH = 64


MAX_START_BATCHES = 1000  # batches tried before `WinnableStarts` gives up


# Steps of the evader's travel by which a winnable start must be won (see `WinnableRule`).
MARGIN_STEPS = 2


# Least t_f* of a winnable start, seconds: 20 steps of the default dt, so that the step by which a
# discrete game ends late is at most 5 % of the ratio T / t_f* (see `WinnableRule`).
MIN_VALUE = 1.0


def check_terminals(terminals: Sequence[str]) -> tuple[Terminal, ...]:
    """`terminals` as a tuple, or ValueError unless it is a non-empty subset of bar, corner."""
    if not terminals or any(t not in WINNABLE_TERMINALS for t in terminals):
        raise ValueError(
            f"winnable_terminals must be one or more of {WINNABLE_TERMINALS}, got {terminals!r}"
        )
    return tuple(terminals)  # type: ignore[return-value]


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
