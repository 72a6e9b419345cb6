"""Where a game of corner tracking starts: the random start distribution, the starts' rule, and
what a start sampler is.

`draw_positions` draws candidate starts (the env's and the batched engine's draws, and the
winnable-start samplers'); `start_problem` says why a position cannot be a start; `draw_start` is
the env's whole draw, redrawn until the two agents see each other.

A *start sampler* puts the games somewhere else, for example where one role wins
(`policies.starts`): the env's views take one as `starts`, in one of two forms.

| protocol              | draws                                  | taken by                      |
|-----------------------|----------------------------------------|-------------------------------|
| `StartSampler`        | one game's start:                      | `SingleAgentEnv`,             |
|                       | `draw_start(rng, config)`              | `gymnasium.make(id, starts=)` |
| `BatchedStartSampler` | the starts of the games `games` of N:  | `corner_env.vector`'s envs,   |
|                       | `draw(games, seed)`                    | `gymnasium.make_vec(id, ...)` |

The one-game form draws from the view's generator, so `reset(seed=s)` draws the same starts
again; the N-game form keeps its own generators and is reseeded by the `seed` the vector env's
`reset(seed=s)` passes it. Either form's start may be refused by the env (a grazing line of
sight, on which the env's sight test and a planner's can disagree): the env then draws again,
up to START_REDRAWS times in a row.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from corner_env.config import CONTACT_GAP, GameConfig
from corner_env.geometry import distance_to_obstacle, in_obstacle, in_star_region

__all__ = [
    "MAX_START_DRAWS",
    "START_REDRAWS",
    "BatchedStartSampler",
    "StartSampler",
    "draw_positions",
    "draw_start",
    "start_problem",
]

MAX_START_DRAWS = 10_000  # random start candidates tried before giving up

# A sampler's starts the env may refuse in a row before the sampler is taken to be broken.
START_REDRAWS = 100

Point = tuple[float, float]


@runtime_checkable
class StartSampler(Protocol):
    """One game's start: `draw_start(rng, config)` returns the (pursuer, evader) world positions
    of a start of `config`'s game, drawn from `rng` (the view's generator) alone, so that the
    same generator state gives the same start. (Its method is not the batched form's `draw`, so
    that neither form is taken for the other.)"""

    def draw_start(self, rng: np.random.Generator, config: GameConfig) -> tuple[Point, Point]: ...


@runtime_checkable
class BatchedStartSampler(Protocol):
    """Starts for the games of N that (re)start: `draw(games, seed)` returns the (k, 2) pursuer
    and evader world positions of the k games `games` (indices). A `seed` (from
    `reset(seed=...)`) reseeds the sampler first, also when `games` is empty (the reset's options
    gave the starts). A sampler built for a number of games says so in `n_games`, which a vector
    env then checks against its own. A sampler may also have `record(games, final_info)`, which
    the vector envs call with the games that just ended and their last infos ("time",
    "outcome", ...) before restarting them (a curriculum learns from it where the learner plays
    worst), and `configs(games)`, the game each of those games plays (drawn games); a `draw` that
    gives None starts leaves them to the game batch's own draw, in each game's game."""

    def draw(
        self, games: np.ndarray, seed: int | None = None
    ) -> tuple[ArrayLike | None, ArrayLike | None]: ...


def draw_positions(
    rng: np.random.Generator,
    corner_angle: float,
    distance: tuple[float, float],
    n: int,
    outside_star: bool,
) -> np.ndarray:
    """n candidate starts of the env's distribution (the env's Starting State), as an (m, 2) array.

    Distance from the corner uniform in `distance`, polar angle uniform over free space (outside
    S* when `outside_star`: the wedges (alpha - pi, 0) and (alpha, pi), both pi - alpha wide, laid
    end to end). Candidates in the obstacle or within CONTACT_GAP of it (only its edges can be
    drawn in it), or in S* when `outside_star`, are dropped, so m <= n. Batch samplers (training's
    winnable starts) use it too. It does not know the arena: a candidate of a range that reaches
    the arena's half-width can lie within CONTACT_GAP of a wall, which `reset` refuses
    (`start_problem` says whether a start is allowed).
    """
    radius = rng.uniform(distance[0], distance[1], n)
    if outside_star:
        width = math.pi - corner_angle
        offset = rng.uniform(0.0, 2.0 * width, n)
        angle = np.where(
            offset < width, corner_angle - math.pi + offset, corner_angle + (offset - width)
        )
    else:
        angle = rng.uniform(corner_angle - math.pi, math.pi, n)
    xy = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)
    keep = distance_to_obstacle(xy[:, 0], xy[:, 1], corner_angle) >= CONTACT_GAP
    if outside_star:
        keep &= np.logical_not(in_star_region(xy[:, 0], xy[:, 1], corner_angle))
    return xy[keep]


def start_problem(x: float, y: float, config: GameConfig) -> str | None:
    """Why (x, y) cannot be a start (a phrase), or None if it can.

    A start keeps CONTACT_GAP from the walls and from the obstacle, as the physics keeps every
    agent: pymunk cannot tell which side of a surface a point closer than about 1e-15 lies on, and
    an agent there could be stuck for good.
    """
    half = config.arena_half_width
    if max(abs(x), abs(y)) > half - CONTACT_GAP:
        return (
            f"is on a wall or outside the arena: it needs |x| and |y| <= arena_half_width - "
            f"CONTACT_GAP = {half} - {CONTACT_GAP}"
        )
    if in_obstacle(x, y, config.corner_angle):
        return (
            "is in the obstacle (polar angles [pi, pi + corner_angle], its edges and the corner "
            "included)"
        )
    if distance_to_obstacle(x, y, config.corner_angle) < CONTACT_GAP:
        return f"is within CONTACT_GAP = {CONTACT_GAP} of the obstacle's edges or corner"
    return None


def draw_start(
    rng: np.random.Generator,
    config: GameConfig,
    sees: Callable[[Point, Point], bool],
    pursuer: Point | None = None,
    evader: Point | None = None,
) -> tuple[Point, Point]:
    """The env's start: the given positions, the others drawn one candidate pair at a time until
    the pair keeps the starts' rule and `sees` each other; ValueError after MAX_START_DRAWS."""
    if pursuer is not None and evader is not None:
        return pursuer, evader
    for _ in range(MAX_START_DRAWS):
        candidate_pursuer = (
            pursuer
            if pursuer is not None
            else _draw_one(rng, config, config.pursuer_distance, True)
        )
        candidate_evader = (
            evader if evader is not None else _draw_one(rng, config, config.evader_distance, False)
        )
        if candidate_pursuer is None or candidate_evader is None:
            continue
        if sees(candidate_pursuer, candidate_evader):
            return candidate_pursuer, candidate_evader
    raise ValueError(
        f"no random start found in {MAX_START_DRAWS} draws of pursuer_distance = "
        f"{config.pursuer_distance} and evader_distance = {config.evader_distance}: no pair "
        "saw each other; widen them or give starts in reset options"
    )


def _draw_one(
    rng: np.random.Generator, config: GameConfig, distance: tuple[float, float], outside_star: bool
) -> Point | None:
    """One candidate start, or None where it broke the starts' rule or (pursuer) lay in S*."""
    xy = draw_positions(rng, config.corner_angle, distance, 1, outside_star)
    if not len(xy):
        return None
    x, y = float(xy[0, 0]), float(xy[0, 1])
    return (x, y) if start_problem(x, y, config) is None else None
