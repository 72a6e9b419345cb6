"""A curriculum of the hard starts among those the evader can win.

From most of the env's random starts the pursuer reaches S* whatever happens, and there no
ratio T / t_f* exists to learn or to measure; training and evaluation draw from the env's start
distribution conditioned on the evader winning (the rule and its samplers are
`policies.starts`': `WinnableRule`, `draw_winnable_start`, `BatchedWinnableStarts`).
`HardStarts` (`--hard-start-share`) replays a share of them from those the learner played worst.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from corner_env import check_role
from policies.starts import BatchedWinnableStarts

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
