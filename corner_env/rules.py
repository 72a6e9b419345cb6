"""The rules of corner tracking, once: roles, outcomes, the observation's layout and the scoring.

Both engines, the pymunk env (`corner_env.corner_tracking`) and the batched engine
(`corner_env.batched`), play by these functions; neither restates them. The scalar ones
(`in_star`, `score_step`, `encode_observations`) are plain Python over floats and arrays, so that
the batched engine compiles them with numba into its kernel and the env calls them as they are:
the same arithmetic either way.

The observation (the same for both agents, the game is fully observed), `OBSERVATION_SIZE`
float32 entries:

| Index | Constant                  | Entry                                          |
|-------|---------------------------|------------------------------------------------|
| 0, 1  | `PURSUER_POSITION`        | pursuer position x, y / arena_half_width       |
| 2, 3  | `EVADER_POSITION`         | evader position x, y / arena_half_width        |
| 4, 5  | `PURSUER_START`           | pursuer start position x, y / arena_half_width |
| 6, 7  | `EVADER_START`            | evader start position x, y / arena_half_width  |
| 8     | `TIME`                    | elapsed time / horizon (steps / max_cycles)    |
| 9     | `LOS`                     | line of sight: 1.0 visible, 0.0 not            |
"""

from __future__ import annotations

import math
from typing import Final, Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike

from corner_env.config import GameConfig

__all__ = [
    "EVADER",
    "EVADER_POSITION",
    "EVADER_START",
    "LOS",
    "OBSERVATION_SIZE",
    "OUTCOMES",
    "PURSUER",
    "PURSUER_POSITION",
    "PURSUER_START",
    "TIME",
    "Observation",
    "Observations",
    "Role",
    "check_role",
    "decode_observation",
    "decode_observations",
    "encode_observation",
    "encode_observations",
    "in_range",
    "in_star",
    "is_terminated",
    "is_truncated",
    "observation_bounds",
    "observed_steps",
    "other_role",
    "score_step",
    "unseen_because",
]

PURSUER: Final = "pursuer"
EVADER: Final = "evader"
Role = Literal["pursuer", "evader"]

# What ended a game, by name (the env's info "outcome") and by code (the batched engine's
# `outcome` array, an index into OUTCOMES; RUNNING while the game goes on).
OUTCOME_ESCAPED = "escaped"
OUTCOME_PURSUER_IN_STAR = "pursuer_in_star"
OUTCOME_TIMEOUT = "timeout"
OUTCOMES: tuple[str | None, ...] = (None, OUTCOME_ESCAPED, OUTCOME_PURSUER_IN_STAR, OUTCOME_TIMEOUT)
RUNNING, ESCAPED, PURSUER_IN_STAR, TIMEOUT = range(4)

# The observation's layout (the module docstring's table): the first index of each entry.
PURSUER_POSITION = 0
EVADER_POSITION = 2
PURSUER_START = 4
EVADER_START = 6
POSITIONS = 4  # the positions fill entries 0 to 2 * POSITIONS - 1, (x, y) each
TIME = 8
LOS = 9
OBSERVATION_SIZE = 10


def check_role(role: str) -> Role:
    """`role` itself, or ValueError unless it is 'pursuer' or 'evader'."""
    if role not in (PURSUER, EVADER):
        raise ValueError(f"role must be 'pursuer' or 'evader', got {role!r}")
    return role  # type: ignore[return-value]


def other_role(role: Role) -> Role:
    """The opponent's role."""
    return EVADER if role == PURSUER else PURSUER


@overload
def in_star(x: float, y: float, star_sin: float, star_cos: float) -> bool: ...
@overload
def in_star(
    x: np.ndarray | float, y: np.ndarray | float, star_sin: float, star_cos: float
) -> np.ndarray | bool: ...
def in_star(
    x: np.ndarray | float, y: np.ndarray | float, star_sin: float, star_cos: float
) -> np.ndarray | bool:
    """Whether (x, y) lies in the closed star region S*, the wedge of polar angles
    [0, corner_angle] (star_sin, star_cos: the sine and cosine of corner_angle).

    For corner_angle < pi the wedge is convex: the half-plane above the x-axis and the one
    clockwise of the ray at corner_angle (a cross product). Arrays broadcast as numpy's.
    """
    return (y >= 0.0) & (star_sin * x - star_cos * y >= 0.0)


def in_range(px: float, py: float, ex: float, ey: float, sensing_range: float) -> bool:
    """Whether the evader at (ex, ey) lies within the sensing range of the pursuer at (px, py);
    always, for an infinite range. (A square root, which IEEE rounds exactly, so the compiled
    kernel and the env agree to the last bit; math.hypot compiled is the C library's.)"""
    dx, dy = ex - px, ey - py
    return math.sqrt(dx * dx + dy * dy) <= sensing_range


def unseen_because(
    pursuer: tuple[float, float], evader: tuple[float, float], sensing_range: float
) -> str:
    """Why a pursuer does not see an evader, as a phrase for an error message."""
    if not in_range(*pursuer, *evader, sensing_range):
        return f"they are farther apart than sensing_range = {sensing_range}"
    return "the obstacle blocks the line between them"


def score_step(
    los: bool,
    pursuer_in_star: bool,
    terminate_in_star: bool,
    steps: int,
    max_cycles: int,
    dt: float,
) -> tuple[float, int]:
    """The pursuer's reward for the step just made and the game's outcome code after it.

    `steps` counts the steps made, this one included. A broken line of sight scores 0 and ends
    the game (ESCAPED); a pursuer in S* (where `terminate_in_star`) scores this step's dt plus
    the rest of the horizon, since from S* it would see the evader forever (PURSUER_IN_STAR);
    otherwise the step scores dt, and the horizon's last step ends the game (TIMEOUT). The
    evader's reward is 0.0 minus the pursuer's.
    """
    if not los:
        return 0.0, ESCAPED
    if terminate_in_star and pursuer_in_star:
        return (max_cycles - steps + 1) * dt, PURSUER_IN_STAR
    if steps >= max_cycles:
        return dt, TIMEOUT
    return dt, RUNNING


def is_terminated(outcome: int) -> bool:
    """Whether an outcome code ends the game by termination (sight broken, pursuer in S*)."""
    return outcome == ESCAPED or outcome == PURSUER_IN_STAR


def is_truncated(outcome: int) -> bool:
    """Whether an outcome code ends the game by truncation (the horizon reached)."""
    return outcome == TIMEOUT


def observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """The observation space's (low, high), float32: positions in [-1, 1], time and sight in
    [0, 1]."""
    low = np.full(OBSERVATION_SIZE, -1.0, dtype=np.float32)
    low[TIME] = low[LOS] = 0.0
    return low, np.ones(OBSERVATION_SIZE, dtype=np.float32)


def encode_observation(
    pursuer: tuple[float, float],
    evader: tuple[float, float],
    pursuer_start: tuple[float, float],
    evader_start: tuple[float, float],
    steps: int,
    los: bool,
    config: GameConfig,
) -> np.ndarray:
    """One game's observation, (OBSERVATION_SIZE,) float32, from world positions and the steps
    made; the arithmetic of `encode_observations`, on plain floats."""
    scale = 1.0 / config.arena_half_width
    # One array from one tuple, in the layout's order (PURSUER_POSITION, EVADER_POSITION,
    # PURSUER_START, EVADER_START, TIME, LOS): the env makes one every step.
    return np.array(
        (
            pursuer[0] * scale,
            pursuer[1] * scale,
            evader[0] * scale,
            evader[1] * scale,
            pursuer_start[0] * scale,
            pursuer_start[1] * scale,
            evader_start[0] * scale,
            evader_start[1] * scale,
            steps / config.max_cycles,
            1.0 if los else 0.0,
        ),
        dtype=np.float32,
    )


def encode_observations(
    positions: np.ndarray,
    starts: np.ndarray,
    steps: np.ndarray,
    los: np.ndarray,
    scale: float,
    max_cycles: int,
    observations: np.ndarray,
) -> None:
    """N games' observations into `observations` ((N, OBSERVATION_SIZE) float32), in place.

    positions and starts are (N, 2 agents: pursuer then evader, x / y) world coordinates; scale
    is 1 / arena_half_width; steps and los are (N,).
    """
    for game in range(positions.shape[0]):
        for axis in range(2):
            observations[game, PURSUER_POSITION + axis] = positions[game, 0, axis] * scale
            observations[game, EVADER_POSITION + axis] = positions[game, 1, axis] * scale
            observations[game, PURSUER_START + axis] = starts[game, 0, axis] * scale
            observations[game, EVADER_START + axis] = starts[game, 1, axis] * scale
        observations[game, TIME] = steps[game] / max_cycles
        observations[game, LOS] = 1.0 if los[game] else 0.0


class Observation(NamedTuple):
    """An observation in world coordinates (see `decode_observation`)."""

    pursuer: np.ndarray
    """Pursuer position (x, y)."""
    evader: np.ndarray
    """Evader position (x, y)."""
    pursuer_start: np.ndarray
    """Pursuer position at the start of the episode."""
    evader_start: np.ndarray
    """Evader position at the start of the episode; centre of its reachable disc."""
    time: float
    """Seconds elapsed since the start of the episode."""
    los: bool
    """Whether the two agents saw each other after the last step."""


class Observations(NamedTuple):
    """N games' observations in world coordinates (see `decode_observations`), a row per game."""

    pursuer: np.ndarray
    """(N, 2) pursuer positions."""
    evader: np.ndarray
    """(N, 2) evader positions."""
    pursuer_start: np.ndarray
    """(N, 2) pursuer positions at the start of each episode."""
    evader_start: np.ndarray
    """(N, 2) evader positions at the start of each episode."""
    time: np.ndarray
    """(N,) seconds elapsed since the start of each episode."""
    los: np.ndarray
    """(N,) bool: whether the two agents saw each other after the last step."""


def decode_observation(observation: ArrayLike, config: GameConfig) -> Observation:
    """Undo the observation's normalisation, with the parameters the game was built with.

    Positions come back as float64 arrays in world coordinates; the float32 observation carries
    about seven significant digits.
    """
    entries = np.asarray(observation, dtype=np.float64)
    if entries.shape != (OBSERVATION_SIZE,):
        raise ValueError(
            f"observation must have shape ({OBSERVATION_SIZE},), got shape {entries.shape}"
        )
    positions = entries[: 2 * POSITIONS].reshape(POSITIONS, 2) * config.arena_half_width
    return Observation(
        pursuer=positions[PURSUER_POSITION // 2],
        evader=positions[EVADER_POSITION // 2],
        pursuer_start=positions[PURSUER_START // 2],
        evader_start=positions[EVADER_START // 2],
        time=float(entries[TIME]) * config.horizon,
        los=bool(entries[LOS] > 0.5),
    )


def decode_observations(observations: ArrayLike, config: GameConfig) -> Observations:
    """`decode_observation` of every row of an (N, OBSERVATION_SIZE) array, the same arithmetic:
    positions (N, 2) float64, `time` (N,) float64 seconds, `los` (N,) bool."""
    entries = _rows(observations)
    positions = entries[:, : 2 * POSITIONS].reshape(-1, POSITIONS, 2) * config.arena_half_width
    return Observations(
        pursuer=positions[:, PURSUER_POSITION // 2],
        evader=positions[:, EVADER_POSITION // 2],
        pursuer_start=positions[:, PURSUER_START // 2],
        evader_start=positions[:, EVADER_START // 2],
        time=entries[:, TIME] * config.horizon,
        los=entries[:, LOS] > 0.5,
    )


def observed_steps(observations: ArrayLike, config: GameConfig) -> np.ndarray:
    """The step count of each row of (N, OBSERVATION_SIZE) observations, recovered from the
    float32 time entry (exact below 2**24 steps)."""
    entries = _rows(observations)
    return np.rint(entries[:, TIME] * config.max_cycles).astype(np.int64)


def _rows(observations: ArrayLike) -> np.ndarray:
    """(N, OBSERVATION_SIZE) observations as float64, or ValueError naming the shape."""
    entries = np.asarray(observations, dtype=np.float64)
    if entries.ndim != 2 or entries.shape[1] != OBSERVATION_SIZE:
        raise ValueError(
            f"observations must have shape (N, {OBSERVATION_SIZE}), got shape {entries.shape}"
        )
    return entries
