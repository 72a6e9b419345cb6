"""The value of the game in bulk: t_f*, the winner and the terminal of N games at once.

Each game is reduced and decided as `policies.planner.plan_pursuit` does it (`policies.solver`),
without building its path, so the values are the plan's bit for bit. The value is that of one kind
of game, `SOLVED` (today's: unlimited sensing); `check_solved` refuses a `GameConfig` of another.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from corner_env.config import GameConfig, Scenario
from policies.solver import CORNER_TOL, check_free, check_parameters, decide, reduce_games

CHUNK = 1024  # games processed together by `game_values` and `tracking_time` (memory)
# The kind of game the paper's analysis solves, and so the planner, this value and every player
# built on them: one wedge, unlimited sensing, holonomic agents.
SOLVED = Scenario()


def check_solved(config: GameConfig, solver: str) -> None:
    """ValueError naming `solver` (a player, a tool) unless `config` is a game of the kind the
    game's value solves (`SOLVED`): e.g. "DominantPursuer solves the corner game with unlimited
    sensing (sensing_range = inf), got the corner game with sensing range 3 (sensing_range =
    3.0)". Call it where a config enters code that relies on the value."""
    if config.scenario != SOLVED:
        raise ValueError(f"{solver} solves {SOLVED}, got {config.scenario}")


@dataclass(frozen=True)
class GameValue:
    """Value of the game for a batch of games (arrays of the batch's shape)."""

    tracking_time: np.ndarray  # t_f* in seconds; inf where the pursuer wins
    pursuer_wins: np.ndarray
    terminal: np.ndarray  # "bar", "corner", "star" or "hidden" (see policies.paths.Terminal)


def _positions(name: str, value: ArrayLike, shape: str) -> np.ndarray:
    """`value` as a float array of world positions; TypeError for what is not real numbers."""
    try:
        array = np.asarray(value)
    except ValueError as error:  # rows of different lengths
        raise ValueError(f"{name} must have shape {shape}: {error}") from None
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real numbers, got an array of dtype {array.dtype}")
    array = array.astype(float)
    if array.ndim == 0 or array.shape[-1:] != (2,):
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array


def game_values(
    pursuers: ArrayLike,
    evaders: ArrayLike,
    *,
    corner_angle: float = math.pi / 2,
    pursuer_speed: float = 1.0,
    evader_speed: float = 0.6,
) -> GameValue:
    """The value of the game, t_f*, for N games at once, each with its own pursuer and evader.

    `pursuers` and `evaders` are world positions of shape (N, 2): game i is
    `plan_pursuit(pursuers[i], evaders[i])`, whose tracking_time, winner and terminal it returns
    bit for bit (the same reduction and decision, without building the paths). Raises TypeError
    for positions that are not real numbers, ValueError (naming the argument and the game) for
    shapes other than (N, 2) each, non-finite positions and positions inside the obstacle, and
    for parameters out of range.
    """
    check_parameters(corner_angle, pursuer_speed, evader_speed)
    p = _positions("pursuers", pursuers, "(N, 2)")
    e = _positions("evaders", evaders, "(N, 2)")
    if p.ndim != 2 or e.shape != p.shape:
        raise ValueError(
            f"pursuers and evaders must both have shape (N, 2), got {p.shape} and {e.shape}"
        )
    check_free("pursuers", p[:, 0], p[:, 1], corner_angle, games=True)
    check_free("evaders", e[:, 0], e[:, 1], corner_angle, games=True)
    return _game_values(p, e, corner_angle, pursuer_speed, evader_speed)


def tracking_time(
    pursuer: ArrayLike,
    evader: tuple[float, float],
    *,
    corner_angle: float = math.pi / 2,
    pursuer_speed: float = 1.0,
    evader_speed: float = 0.6,
) -> GameValue:
    """The value of the game, t_f*, for one evader start and many pursuer starts at once.

    `pursuer` is an array of shape (..., 2) of world positions (or one (x, y)); the result has
    shape (...). Raises ValueError for positions inside the obstacle or non-finite, and for
    parameters out of range. (`game_values` gives every game its own evader.)
    """
    check_parameters(corner_angle, pursuer_speed, evader_speed)
    p = _positions("pursuer", pursuer, "(..., 2)")
    e = np.asarray(evader, dtype=float)
    if e.shape != (2,):
        raise ValueError(f"evader must be one (x, y) position, got shape {e.shape}")
    check_free("pursuer", p[..., 0], p[..., 1], corner_angle)
    check_free("evader", e[0:1], e[1:2], corner_angle)
    flat = p.reshape(-1, 2)
    value = _game_values(
        flat, np.broadcast_to(e, flat.shape), corner_angle, pursuer_speed, evader_speed
    )
    shape = p.shape[:-1]
    return GameValue(
        value.tracking_time.reshape(shape),
        value.pursuer_wins.reshape(shape),
        value.terminal.reshape(shape),
    )


def _game_values(
    pursuers: np.ndarray,
    evaders: np.ndarray,
    corner_angle: float,
    pursuer_speed: float,
    evader_speed: float,
) -> GameValue:
    """`game_values` of checked (N, 2) float arrays, CHUNK games at a time (memory)."""
    n = pursuers.shape[0]
    times = np.empty(n)
    terminal = np.empty(n, dtype=object)
    for start in range(0, n, CHUNK):
        sl = slice(start, start + CHUNK)
        # Contiguous columns: numpy's vector kernels then see the same layout as a single game.
        px, py, ex, ey = (
            np.ascontiguousarray(a[sl, j]) for a in (pursuers, evaders) for j in (0, 1)
        )
        times[sl], terminal[sl] = _value_batch(
            px, py, ex, ey, corner_angle, pursuer_speed, evader_speed
        )
    return GameValue(times, terminal == "star", terminal)


def _terminal(value: np.ndarray) -> np.ndarray:
    """How a lost game ends: at the corner when the value is the corner time (to CORNER_TOL)."""
    return np.where(value >= 1.0 - CORNER_TOL, "corner", "bar")


def _value_batch(
    px: np.ndarray,
    py: np.ndarray,
    ex: np.ndarray,
    ey: np.ndarray,
    corner_angle: float,
    pursuer_speed: float,
    evader_speed: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Tracking times and terminals of 1-D arrays of games, as `plan_pursuit` decides each."""
    red = reduce_games(px, py, ex, ey, corner_angle, pursuer_speed, evader_speed)
    times = np.zeros(px.shape)
    terminal = np.full(px.shape, "hidden", dtype=object)
    at_corner = red.length_unit == 0.0  # the evader starts at the corner: it slips behind at once
    terminal[at_corner] = "bar"
    idx = np.flatnonzero(~red.in_star & ~red.hidden & ~at_corner)
    if idx.size:
        dec = decide(red.rho0[idx], red.psi0[idx], red.goal[idx], red.edge[idx])
        times[idx] = np.where(dec.wins, np.inf, dec.value * red.time_unit[idx])
        terminal[idx] = np.where(dec.wins, "star", _terminal(dec.value))
    times[red.in_star] = np.inf
    terminal[red.in_star] = "star"
    return times, terminal
