"""Starts the evader can win: the rule, the sampler and the wrapper that draws them, and a
curriculum of the hard ones.

From most of the env's random starts the pursuer reaches S* whatever happens, and there no
ratio T / t_f* exists to learn or to measure; training and evaluation draw from the env's start
distribution conditioned on the evader winning (`WinnableRule`, `draw_winnable_start`).
`HardStarts` (`--hard-start-share`) replays a share of them from those the learner played worst.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium
import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig, SingleAgentEnv, check_role, draw_positions
from policies.value import game_values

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
    p = np.asarray(pursuers, dtype=float).reshape(-1, 2)
    return _winnable(p, np.broadcast_to(np.asarray(evader, dtype=float), p.shape), config, rule)


def _winnable(
    pursuers: np.ndarray, evaders: np.ndarray, config: GameConfig, rule: WinnableRule
) -> tuple[np.ndarray, np.ndarray]:
    """`winnable` of every pair (pursuers[k], evaders[k]) as a game of its own: one
    `game_values` call for all pairs, one more for the margin of those that pass."""
    game = dict(
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    value = game_values(pursuers, evaders, **game)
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
        accept[accept] = ~game_values(pursuers[accept], farther, **game).pursuer_wins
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
    `draw_winnable_starts` draws many games' starts at once, this one's draws game by game.
    """
    pursuers, evaders, values = draw_winnable_starts([rng], config, rule)
    pursuer, evader = pursuers[0].tolist(), evaders[0].tolist()
    return (pursuer[0], pursuer[1]), (evader[0], evader[1]), float(values[0])


def draw_winnable_starts(
    rngs: Sequence[np.random.Generator], config: GameConfig, rule: WinnableRule | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One winnable start per generator: (pursuers (n, 2), evaders (n, 2), t_f* (n,)), row k
    being exactly what `draw_winnable_start(rngs[k], config, rule)` would return (the same
    draws, the same generator left in the same state).

    Each round draws every game still without a start its evader and its batch of pursuer
    starts, from its own generator, and plans all the batches in one `game_values` call, so n
    games cost about one round of planning rather than n. One generator per game (not one for
    all) is what makes a batched env's game g play the starts of env g of a `DummyVecEnv`.
    """
    rule = rule if rule is not None else WinnableRule()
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
        accept, t = _winnable(np.concatenate([b for _, _, b in drawn]), paired, config, rule)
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
            f"no start the evader wins found in {MAX_START_BATCHES * START_BATCH} draws: with "
            "these speeds and distances the pursuer may win from everywhere; turn "
            "winnable_starts off"
        )
    return pursuers, evaders, values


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


class BatchedWinnableStarts:
    """Winnable starts for the games of a batched vector env (the `starts` of
    `corner_env.vector`'s envs): `draw(games)` gives a start to each game in `games`.

    Game g draws from a generator of its own, seeded seed + g (at construction, and again by
    `draw(..., seed=s)` with s + g): the starts that `WinnableStarts` draws around env g of a
    `DummyVecEnv` seeded seed, so every game batch under it starts the same games.
    """

    def __init__(
        self,
        config: GameConfig,
        n_games: int,
        rule: WinnableRule | None = None,
        *,
        seed: int | None = None,
    ) -> None:
        if isinstance(n_games, bool) or not isinstance(n_games, int) or n_games < 1:
            raise ValueError(f"n_games must be a whole number >= 1, got {n_games!r}")
        self.config = config
        self.rule = rule if rule is not None else WinnableRule()
        self.rule.check_game(config)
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
            drawn = draw_winnable_starts(picked, self.config, self.rule)
        except ValueError:
            for rng, state in zip(picked, states, strict=True):
                rng.bit_generator.state = state
            raise
        self._rngs = rngs
        return drawn


# Starts a `HardStarts` buffer keeps: about four rollouts' worth of episodes at the defaults.
HARD_START_CAPACITY = 1024


class HardStarts:
    """A curriculum of the starts where the learner plays worst, for the batched vector envs:
    a `share` of the games that start replay a start from a buffer of hard ones, the others draw
    a fresh winnable start from `fresh` (a `BatchedWinnableStarts`).

    Hard means far from the optimum. Every episode that ends is rated by its shortfall: for a
    learned pursuer 1 - T / t_f* (the analytic pursuer's ratio is >= 1), for a learned evader
    T / t_f* - 1 (no evader can break sight before t_f* against the open-loop analytic pursuer),
    T being the tracking time (the horizon where the evader never escaped), and none below 0.
    The buffer keeps the HARD_START_CAPACITY starts of largest shortfall, a replayed start taking
    its newest; a replay picks a start with probability proportional to its shortfall, so that
    starts the learner has learned (shortfall 0) are no longer played and give way to new ones.
    This is Prioritized Level Replay (Jiang, Grefenstette & Rocktaschel, 2021) on the starts;
    the issue's "curriculum on the starts where learners fail" (ST/bar starts for the pursuer).

    The choices come from a generator of their own, seeded by `seed` (and reseeded with the
    fresh starts' by `draw(..., seed=s)`) apart from the games' generators (`_coin_generator`),
    so the same seed gives the same curriculum; with share 0 every start is `fresh`'s draw, as
    without the curriculum.
    """

    def __init__(
        self, fresh: BatchedWinnableStarts, role: str, share: float, *, seed: int | None = None
    ) -> None:
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"hard_start_share must lie in [0, 1], got {share}")
        self.fresh = fresh
        self.config = fresh.config
        self.role = check_role(role)
        self.share = float(share)
        self._rng = _coin_generator(seed)
        n = fresh.n_games
        # The buffer: starts (pursuer xy, evader xy), their t_f* and shortfall; `_serial` tells
        # an entry from the one that replaced it while a game still played the first.
        self.starts = np.empty((0, 4))
        self.values = np.empty(0)
        self.shortfalls = np.empty(0)
        self._serials = np.empty(0, dtype=np.int64)
        self._next_serial = 0
        # What each game plays: its start, t_f*, and the buffer entry it replays (-1: fresh).
        self._playing = np.zeros((n, 4))
        self._playing_value = np.ones(n)
        self._playing_serial = np.full(n, -1, dtype=np.int64)

    def draw(self, games: np.ndarray, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(pursuers, evaders) for `games`, as `BatchedWinnableStarts.draw`: a `share` of them
        (each game by a coin of this sampler's generator) from the buffer, if it has a hard
        start, the rest fresh."""
        games = np.asarray(games, dtype=np.int64)
        if seed is not None:
            self._rng = _coin_generator(seed)
        weights = self.shortfalls
        replay = self._rng.random(games.size) < self.share
        if not weights.sum() > 0.0:
            replay[:] = False
        picks = (
            self._rng.choice(weights.size, size=int(replay.sum()), p=weights / weights.sum())
            if replay.any()
            else np.empty(0, dtype=np.int64)
        )
        pursuers, evaders = np.empty((games.size, 2)), np.empty((games.size, 2))
        fresh = ~replay
        values = np.empty(games.size)
        pursuers[fresh], evaders[fresh], values[fresh] = self.fresh.draw_with_values(
            games[fresh], seed
        )
        pursuers[replay], evaders[replay] = self.starts[picks, :2], self.starts[picks, 2:]
        values[replay] = self.values[picks]
        self._playing[games] = np.concatenate([pursuers, evaders], axis=1)
        self._playing_value[games] = values
        self._playing_serial[games] = -1
        self._playing_serial[games[replay]] = self._serials[picks]
        return pursuers, evaders

    def record(self, games: np.ndarray, final_info: dict[str, Any]) -> None:
        """Rate the episodes of `games` that just ended (their last infos) and keep the hard
        starts (see the class docstring)."""
        games = np.asarray(games, dtype=np.int64)
        escaped = np.asarray(final_info["outcome"]) == "escaped"
        tracked = np.where(escaped, np.asarray(final_info["time"], float), self.config.horizon)
        ratio = tracked / self._playing_value[games]
        shortfall = np.maximum(0.0, 1.0 - ratio if self.role == "pursuer" else ratio - 1.0)
        for game, lack in zip(games.tolist(), shortfall.tolist(), strict=True):
            serial = self._playing_serial[game]
            slot = np.flatnonzero(self._serials == serial) if serial >= 0 else np.empty(0)
            if slot.size:
                self.shortfalls[slot[0]] = lack  # a replay: the start's newest rating
            elif lack > 0.0:
                self._insert(self._playing[game], self._playing_value[game], lack)
            self._playing_serial[game] = -1  # rated once

    def _insert(self, start: np.ndarray, value: float, shortfall: float) -> None:
        if self.shortfalls.size < HARD_START_CAPACITY:
            self.starts = np.vstack([self.starts, start])
            self.values = np.append(self.values, value)
            self.shortfalls = np.append(self.shortfalls, shortfall)
            self._serials = np.append(self._serials, self._next_serial)
        else:
            slot = int(np.argmin(self.shortfalls))
            if not shortfall > self.shortfalls[slot]:
                return
            self.starts[slot], self.values[slot] = start, value
            self.shortfalls[slot], self._serials[slot] = shortfall, self._next_serial
        self._next_serial += 1


def _coin_generator(seed: int | None) -> np.random.Generator:
    """The replay choices' generator for `seed`: (seed, 1) as entropy, a stream apart from the
    games' own generators (seeded seed + g)."""
    return np.random.default_rng(None if seed is None else (seed, 1))
