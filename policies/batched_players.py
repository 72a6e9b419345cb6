"""Batched players: N games' actions from N games' observations, as their single-game twins act.

Each has `act(observations)`, (N, OBSERVATION_SIZE) observations to (N, 2) float32 actions, and
`reset(games, observations)`, called with the games that have just started (the opponents of
`corner_env.vector`'s vector envs). Each acts exactly as its single-game twin in `policies.players`
and `corner_env.scripted` would in every game (tests/test_batched_players.py checks it action for
action): the same decoding of the float32 observation, the same arithmetic, vectorised.

| batched                      | single-game twin                  | cost                          |
|------------------------------|-----------------------------------|-------------------------------|
| `BatchedDominantPursuer`     | `DominantPursuer` (open loop)     | one plan per game start       |
| `BatchedPlanAwareEvader`     | `PlanAwareEvader`                 | one plan per game start       |
| `BatchedCornerRushEvader`    | `corner_env.CornerRushEvader`     | arrays only                   |
| `BatchedRandomEvader`        | `RandomEvader` (seeded)           | arrays only                   |

The planner plans one game at a time (about 0.3 ms), so the two plan-based players cost that per
game start; between starts they only look up tables. A saved model plays all games with one predict
per step (`training.players.model_players.BatchedPolicyPlayer`); any other player (the feedback
pursuer, the shadow-seeking evader) plays through `corner_env.vector.PerGamePlayers`. The two
plan-based players refuse, as their twins do, a game the analysis does not solve
(`policies.value.check_solved`: a finite sensing range), naming themselves."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig
from corner_env.geometry import polar_angle, unit_vector, velocity_toward
from corner_env.rules import (
    Observations,
    decode_observation,
    decode_observations,
    observed_steps,
)
from corner_env.scripted import EDGE_OFFSET
from policies.players import DominantPursuer, PlanAwareEvader
from policies.value import check_solved

__all__ = [
    "BatchedCornerRushEvader",
    "BatchedDominantPursuer",
    "BatchedPlanAwareEvader",
    "BatchedRandomEvader",
]


class _Batched:
    def __init__(self, config: GameConfig | None, n_games: int) -> None:
        self.config = config if config is not None else GameConfig()
        if isinstance(n_games, bool) or not isinstance(n_games, int) or n_games < 1:
            raise ValueError(f"n_games must be a whole number >= 1, got {n_games!r}")
        self.n_games = n_games
        self._started = np.zeros(n_games, dtype=bool)

    def _check_started(self) -> None:
        if not self._started.all():
            game = int(np.flatnonzero(~self._started)[0])
            raise ValueError(f"game {game} has not started: call reset(games, observations)")


class BatchedDominantPursuer(_Batched):
    """`DominantPursuer` (open loop) in every game: its plan made when the game starts, from the
    start positions in the observation, and the plan's position one step ahead at each of the
    episode's step times tabulated then; each step commands `velocity_toward` that target.

    Past the plan's last segment the plan's own rule goes on (final velocity, or standing still
    in S*), computed per step.
    """

    def __init__(self, config: GameConfig | None = None, n_games: int = 1) -> None:
        super().__init__(config, n_games)
        check_solved(self.config, type(self).__name__)
        c = self.config
        self._planner = DominantPursuer(c)
        # Time the single player asks the plan for at step k: the observation's float32 time
        # entry, decoded, plus dt.
        steps = np.arange(c.max_cycles)
        self._times = (
            np.array(steps / c.max_cycles, dtype=np.float32).astype(np.float64) * c.horizon + c.dt
        )
        self._targets = np.zeros((n_games, c.max_cycles, 2))
        self._tabulated = np.zeros(n_games, dtype=np.int64)  # steps covered by the table
        # After the table: origin + velocity * (t - t0).
        self._origin = np.zeros((n_games, 2))
        self._velocity = np.zeros((n_games, 2))
        self._t0 = np.zeros(n_games)
        self.plans: list = [None] * n_games

    def reset(self, games: ArrayLike, observations: ArrayLike) -> None:
        """Plan the games that have just started, from their observations' start positions."""
        for game in np.asarray(games, dtype=np.int64):
            seen = decode_observation(np.asarray(observations)[game], self.config)
            plan = self._planner.plan_for(seen.pursuer_start, seen.evader_start)
            self.plans[game] = plan
            inside = self._times <= plan.duration
            count = int(np.count_nonzero(inside)) if plan.segments else 0
            for k in range(count):
                self._targets[game, k] = plan.position(float(self._times[k]))
            self._tabulated[game] = count
            if not plan.segments:
                origin, velocity, t0 = plan.start, (0.0, 0.0), 0.0
            else:
                last = plan.segments[-1]
                origin, t0 = last.end, last.t1
                velocity = (0.0, 0.0) if plan.pursuer_wins else last.velocity_at(last.t1)
            self._origin[game], self._velocity[game], self._t0[game] = origin, velocity, t0
            self._started[game] = True

    def act(self, observations: ArrayLike) -> np.ndarray:
        self._check_started()
        c = self.config
        seen = decode_observations(observations, c)
        step = observed_steps(observations, c)
        games = np.arange(self.n_games)
        in_table = step < self._tabulated
        targets = np.empty((self.n_games, 2))
        targets[in_table] = self._targets[games[in_table], step[in_table]]
        later = ~in_table
        elapsed = (seen.time[later] + c.dt) - self._t0[later]
        targets[later] = self._origin[later] + self._velocity[later] * elapsed[:, None]
        return velocity_toward(seen.pursuer, targets, c.pursuer_speed * c.dt)


class BatchedCornerRushEvader(_Batched):
    """`corner_env.CornerRushEvader` in every game (it needs no memory, so no reset)."""

    def __init__(self, config: GameConfig | None = None, n_games: int = 1) -> None:
        super().__init__(config, n_games)
        self._started[:] = True
        alpha = self.config.corner_angle
        # The two hidden edges' directions and outward normals, as the single player computes them.
        self._along = np.array(
            [
                (math.cos(math.pi), math.sin(math.pi)),
                (math.cos(math.pi + alpha), math.sin(math.pi + alpha)),
            ]
        )
        self._off = np.array(
            [
                (math.cos(math.pi / 2.0), math.sin(math.pi / 2.0)),
                (
                    math.cos(math.pi + alpha + math.pi / 2.0),
                    math.sin(math.pi + alpha + math.pi / 2.0),
                ),
            ]
        )

    def reset(self, games: ArrayLike, observations: ArrayLike) -> None:
        """Nothing to remember."""

    def act(self, observations: ArrayLike) -> np.ndarray:
        c = self.config
        return self._act(decode_observations(observations, c))

    def _act(self, seen: Observations) -> np.ndarray:
        alpha = self.config.corner_angle
        pursuer_angle = polar_angle(seen.pursuer[:, 0], seen.pursuer[:, 1], alpha)
        edge = np.where(pursuer_angle < alpha / 2.0, 0, 1)
        along_dir, off_dir = self._along[edge], self._off[edge]
        ex, ey = seen.evader[:, 0], seen.evader[:, 1]
        along = ex * along_dir[:, 0] + ey * along_dir[:, 1]
        off = ex * off_dir[:, 0] + ey * off_dir[:, 1]
        behind_beside_other_edge = (along < 0.0) & (off <= 0.0)
        on_edge = (along > -EDGE_OFFSET) & (-EDGE_OFFSET < off) & (off < 2.0 * EDGE_OFFSET)
        on_edge &= ~behind_beside_other_edge
        targets = EDGE_OFFSET * off_dir
        reach = self.config.evader_speed * self.config.dt
        actions = velocity_toward(seen.evader, targets, reach)
        actions[on_edge] = unit_vector(along_dir[on_edge])
        return actions


class BatchedRandomEvader(_Batched):
    """`RandomEvader(seed=seeds[g])` in game g: a uniformly random heading every step.

    The single player re-seeds its generator at every reset, so each episode of a game repeats
    one sequence of headings; it is drawn once per seed, with the single player's draws.
    """

    def __init__(
        self, config: GameConfig | None = None, n_games: int = 1, seeds: ArrayLike | None = None
    ) -> None:
        super().__init__(config, n_games)
        seeds = np.zeros(n_games, dtype=np.int64) if seeds is None else np.asarray(seeds)
        if seeds.shape != (n_games,):
            raise ValueError(
                f"seeds must have one seed per game, shape ({n_games},), got {seeds.shape}"
            )
        tables = {}
        for seed in set(seeds.tolist()):
            rng = np.random.default_rng(seed)
            angles = [rng.uniform(-math.pi, math.pi) for _ in range(self.config.max_cycles)]
            tables[seed] = [(math.cos(a), math.sin(a)) for a in angles]
        self._headings = np.array([tables[seed] for seed in seeds.tolist()], dtype=np.float32)

    def reset(self, games: ArrayLike, observations: ArrayLike) -> None:
        self._started[np.asarray(games, dtype=np.int64)] = True

    def act(self, observations: ArrayLike) -> np.ndarray:
        self._check_started()
        step = observed_steps(observations, self.config)
        return self._headings[np.arange(self.n_games), step]


class BatchedPlanAwareEvader(_Batched):
    """`PlanAwareEvader` in every game: the attack point from the open-loop plan, made when the
    game starts; a straight run at it, or the corner rush where the plan ends at the corner."""

    def __init__(self, config: GameConfig | None = None, n_games: int = 1) -> None:
        super().__init__(config, n_games)
        check_solved(self.config, type(self).__name__)
        self._planner = PlanAwareEvader(self.config)
        self._corner = BatchedCornerRushEvader(self.config, n_games)
        self._direction = np.zeros((n_games, 2), dtype=np.float32)
        self._rushes = np.zeros(n_games, dtype=bool)

    def reset(self, games: ArrayLike, observations: ArrayLike) -> None:
        for game in np.asarray(games, dtype=np.int64):
            seen = decode_observation(np.asarray(observations)[game], self.config)
            target = self._planner.attack_point(seen.pursuer_start, seen.evader_start)
            self._rushes[game] = not target.any()
            self._direction[game] = unit_vector((target - seen.evader_start)[None])[0]
            self._started[game] = True

    def act(self, observations: ArrayLike) -> np.ndarray:
        self._check_started()
        actions = self._direction.copy()
        if self._rushes.any():
            rush = self._corner._act(decode_observations(observations, self.config))
            actions[self._rushes] = rush[self._rushes]
        return actions
