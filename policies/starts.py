"""Winnable starts: the starts of the env's distribution that one role wins with optimal play, by
the game's value, and the start samplers that draw them for the env's views.

From most of the env's random starts the pursuer reaches S* whatever happens, and there no ratio
T / t_f* exists to learn or to measure. A start the evader wins is one whose optimal play ends at
the bar or by the corner escape, by the margins of `WinnableRule` (the rule training and
evaluation draw by); a start the pursuer wins is one whose optimal pursuit reaches S*.

The samplers keep `corner_env.starts`' protocols, so the env's views take them as `starts`:

    >>> import gymnasium
    >>> from policies import WinnableStarts
    >>> env = gymnasium.make("corner_env:corner_env/CornerTrackingEvader-v1",
    ...                      starts=WinnableStarts("evader"))

`WinnableStarts(role)` draws one game's start (`corner_env.starts.StartSampler`, the single-agent
view's `starts`); `BatchedWinnableStarts(config, n_games)` draws the starts of N games, a
generator per game (`corner_env.starts.BatchedStartSampler`, the vector envs' `starts`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig, Role, check_role, draw_positions
from corner_env.rules import EVADER, other_role
from policies.value import check_solved, game_values

__all__ = [
    "MARGIN_STEPS",
    "MIN_VALUE",
    "WINNABLE_TERMINALS",
    "BatchedWinnableStarts",
    "Terminal",
    "WinnableRule",
    "WinnableStarts",
    "check_terminals",
    "draw_winnable_start",
    "draw_winnable_starts",
    "winnable",
]

Terminal = Literal["bar", "corner"]


WINNABLE_TERMINALS: tuple[Terminal, ...] = ("bar", "corner")  # how the evader's wins end


# Pursuer starts tried at once against one evader start (the game's value is vectorised over
# pursuer starts, so a batch costs little more than one start).
START_BATCH = 64


MAX_START_BATCHES = 1000  # batches tried before a draw gives up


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
    return cast(tuple[Terminal, ...], tuple(terminals))  # each one checked above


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
    p = np.asarray(pursuers, dtype=float).reshape(-1, 2)
    return _winnable(p, np.broadcast_to(np.asarray(evader, dtype=float), p.shape), config, rule)


def _game(config: GameConfig) -> dict[str, float]:
    """The value's parameters of `config`'s game, which must be one the value solves."""
    check_solved(config, "the winnable-start rule")
    return {
        "corner_angle": config.corner_angle,
        "pursuer_speed": config.pursuer_speed,
        "evader_speed": config.evader_speed,
    }


def _winnable(
    pursuers: np.ndarray, evaders: np.ndarray, config: GameConfig, rule: WinnableRule
) -> tuple[np.ndarray, np.ndarray]:
    """`winnable` of every pair (pursuers[k], evaders[k]) as a game of its own: one
    `game_values` call for all pairs, one more for the margin of those that pass."""
    value = game_values(pursuers, evaders, **_game(config))
    t = value.tracking_time
    accept = (t > 0.0) & (t >= rule.min_value) & (t < config.horizon)
    accept &= np.isin(value.terminal, list(rule.terminals))
    if rule.margin_steps and accept.any():
        near = evaders[accept]
        # math.hypot, not np.hypot: the two can differ in the last bit, and the margin's test is
        # a verdict on the edge of a win.
        distance = np.array([math.hypot(x, y) for x, y in near.tolist()])
        back = 1.0 + rule.margin_steps * config.evader_speed * config.dt / distance
        farther = near * back[:, None]
        accept[accept] = ~game_values(pursuers[accept], farther, **_game(config)).pursuer_wins
    return accept, t


def _won(
    pursuers: np.ndarray, evaders: np.ndarray, config: GameConfig, rule: WinnableRule | None
) -> tuple[np.ndarray, np.ndarray]:
    """Which pairs are won, and their t_f*: by the evader by `rule`, by the pursuer (reaching
    S*) where there is no rule (see `_rule_of`)."""
    if rule is not None:
        return _winnable(pursuers, evaders, config, rule)
    value = game_values(pursuers, evaders, **_game(config))
    return value.pursuer_wins, value.tracking_time


def _rule_of(role: Role, rule: WinnableRule | None) -> WinnableRule | None:
    """The rule the starts `role` wins keep: `rule` for the evader (None: `WinnableRule()`),
    none for the pursuer, whose win is reaching S* (ValueError if one is given)."""
    if check_role(role) == EVADER:
        return rule if rule is not None else WinnableRule()
    if rule is not None:
        raise ValueError(
            "rule is the rule of the evader's wins; a start the pursuer wins is one its optimal "
            f"pursuit reaches S* from, with no rule to give (got {rule!r})"
        )
    return None


def draw_winnable_start(
    rng: np.random.Generator,
    config: GameConfig,
    rule: WinnableRule | None = None,
    *,
    role: Role = EVADER,
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """A random (pursuer, evader, t_f*) of the env's distribution that `role` wins with optimal
    play. The evader's (the default, the starts training plays for either learner): 0 < t_f* <
    horizon, t_f* >= `rule.min_value`, the planner's terminal in `rule.terminals`, and the evader
    still wins from `rule.margin_steps` steps of its travel farther out along its ray from the
    corner (`rule` None: `WinnableRule()`). The pursuer's: its optimal pursuit reaches S*
    (t_f* infinite), and `rule` must be None.

    Why the margin: the planner's game is played in continuous time, the env's in steps of dt.
    Where the pursuer would reach S* (or the corner) within a step of the evader's escape, the
    discrete game can go either way, and no evader's ratio T / t_f* would mean much there.
    Why the least value: the env sees an escape at the end of the step it happens in, so even the
    best evader's T exceeds t_f* by up to dt; at t_f* = dt that alone doubles the ratio.

    Exact rejection sampling of the env's start distribution would plan one pair at a time (about
    2 ms each, 9 tries per accepted start); instead one evader start is paired with a batch of
    pursuer starts, planned at once, and one of the accepted pairs is returned at random. The
    planner's t_f* = 0 ("hidden") marks pairs out of sight, which the env would not draw either
    and neither role's rule accepts. `draw_winnable_starts` draws many games' starts at once,
    this one's draws game by game.
    """
    pursuers, evaders, values = draw_winnable_starts([rng], config, rule, role=role)
    pursuer, evader = pursuers[0].tolist(), evaders[0].tolist()
    return (pursuer[0], pursuer[1]), (evader[0], evader[1]), float(values[0])


def draw_winnable_starts(
    rngs: Sequence[np.random.Generator],
    config: GameConfig,
    rule: WinnableRule | None = None,
    *,
    role: Role = EVADER,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One winnable start per generator: (pursuers (n, 2), evaders (n, 2), t_f* (n,)), row k
    being exactly what `draw_winnable_start(rngs[k], config, rule, role=role)` would return (the
    same draws, the same generator left in the same state).

    Each round draws every game still without a start its evader and its batch of pursuer
    starts, from its own generator, and plans all the batches in one `game_values` call, so n
    games cost about one round of planning rather than n. One generator per game (not one for
    all) is what makes a batched env's game g play the starts of env g of a `DummyVecEnv`.
    """
    role = check_role(role)
    rule = _rule_of(role, rule)
    if rule is not None:
        rule.check_game(config)
    n = len(rngs)
    pursuers, evaders, values = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    alpha = config.corner_angle
    waiting = np.arange(n)
    for _ in range(MAX_START_BATCHES):
        if not waiting.size:
            break
        drawn: list[tuple[int, np.ndarray, np.ndarray]] = []
        for game in waiting.tolist():
            rng = rngs[game]
            evader = draw_positions(rng, alpha, config.evader_distance, 1, outside_star=False)
            batch = draw_positions(rng, alpha, config.pursuer_distance, START_BATCH, True)
            if len(evader) and len(batch):
                drawn.append((game, evader[0], batch))
        if not drawn:
            continue
        sizes = [len(batch) for _, _, batch in drawn]
        paired = np.repeat(np.array([evader for _, evader, _ in drawn]), sizes, axis=0)
        accept, t = _won(np.concatenate([b for _, _, b in drawn]), paired, config, rule)
        found = np.zeros(n, dtype=bool)
        first = 0
        for game, evader, batch in drawn:
            ok = np.flatnonzero(accept[first : first + len(batch)])
            if ok.size:
                k = int(rngs[game].choice(ok))
                pursuers[game], evaders[game], values[game] = batch[k], evader, t[first + k]
                found[game] = True
            first += len(batch)
        waiting = waiting[~found[waiting]]
    if waiting.size:
        raise ValueError(
            f"no start the {role} wins found in {MAX_START_BATCHES * START_BATCH} draws: with "
            f"these speeds and distances the {other_role(role)} may win from everywhere; turn "
            "winnable starts off"
        )
    return pursuers, evaders, values


class WinnableStarts:
    """Starts `role` wins with optimal play, for one game: a `corner_env.starts.StartSampler`,
    the single-agent view's `starts` (`SingleAgentEnv(role, starts=WinnableStarts(role))`).

    `draw_start(rng, config)` is `draw_winnable_start(rng, config, rule, role=role)`'s pursuer and
    evader, drawn from the view's generator (seeded by its `reset(seed=...)`). The evader's
    starts keep `rule` (None: `WinnableRule()`, training's default); the pursuer's take none.
    """

    def __init__(self, role: Role, rule: WinnableRule | None = None) -> None:
        self.role = check_role(role)
        self.rule = _rule_of(self.role, rule)

    def draw_start(
        self, rng: np.random.Generator, config: GameConfig
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """A (pursuer, evader) start of `config`'s game that the role wins."""
        pursuer, evader, _ = draw_winnable_start(rng, config, self.rule, role=self.role)
        return pursuer, evader

    def __repr__(self) -> str:
        return f"WinnableStarts({self.role!r}, rule={self.rule!r})"


class BatchedWinnableStarts:
    """Winnable starts for the games of a vector env: a `corner_env.starts.BatchedStartSampler`
    (the `starts` of `corner_env.vector`'s envs and of `gymnasium.make_vec`): `draw(games)`
    gives a start to each game in `games`, one `draw_winnable_starts` for all.

    `role` is the one who wins them: the evader by default (by `rule`, None: `WinnableRule()`),
    the starts the training scripts play for either learner. Game g draws from a generator of
    its own, seeded seed + g (at construction, and again by `draw(..., seed=s)` with s + g):
    the starts that a single-agent view with `WinnableStarts(role, rule)` draws as env g of a
    `DummyVecEnv` seeded seed, so the batched env and `make_vec_env`'s start the same games.
    """

    def __init__(
        self,
        config: GameConfig,
        n_games: int,
        rule: WinnableRule | None = None,
        *,
        role: Role = EVADER,
        seed: int | None = None,
    ) -> None:
        if isinstance(n_games, bool) or not isinstance(n_games, int) or n_games < 1:
            raise ValueError(f"n_games must be a whole number >= 1, got {n_games!r}")
        self.role = check_role(role)
        self.rule = _rule_of(self.role, rule)
        if self.rule is not None:
            self.rule.check_game(config)
        self.config = config
        self.n_games = n_games
        self._rngs = self._generators(seed)

    def _generators(self, seed: int | None) -> list[np.random.Generator]:
        return [
            np.random.default_rng(None if seed is None else seed + g) for g in range(self.n_games)
        ]

    def draw(self, games: np.ndarray, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(pursuers, evaders), (k, 2) each, for the k games `games` (their indices); `seed`
        first reseeds every game's generator, even with no game to draw for. A draw that fails
        (no winnable start found) leaves the generators as they were."""
        pursuers, evaders, _ = self.draw_with_values(games, seed)
        return pursuers, evaders

    def draw_with_values(
        self, games: np.ndarray, seed: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`draw`, and the t_f* of each start, which the draw has planned anyway."""
        rngs = self._rngs if seed is None else self._generators(seed)
        picked = [rngs[g] for g in np.asarray(games, dtype=np.int64).tolist()]
        states = [rng.bit_generator.state for rng in picked]
        try:
            drawn = draw_winnable_starts(picked, self.config, self.rule, role=self.role)
        except ValueError:
            for rng, state in zip(picked, states, strict=True):
                rng.bit_generator.state = state
            raise
        self._rngs = rngs
        return drawn
