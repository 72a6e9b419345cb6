"""Corner tracking: a pursuer keeps an evader in sight around the corner of an obstacle.

## Description

The visibility-based pursuit-evasion game of Zou and Bhattacharya, "On Optimal Pursuit Trajectories
for Visibility-Based Target-Tracking Game" (IEEE T-RO), section III. Two holonomic agents move in
the plane around the single corner of a convex obstacle. The pursuer (the paper's observer) wants
to keep the evader (the target) in its line of sight for as long as possible; the evader wants to
break the line of sight as soon as possible, by slipping behind the corner. Once the pursuer reaches
the star region S*, the wedge opposite the obstacle, it sees all of free space and has won.

World frame: the corner is the origin; the obstacle is the wedge of polar angles
[pi, pi + corner_angle] (edge E1 on the negative x-axis, edge E2 at polar angle
pi + corner_angle), clipped to a square arena of half-width `arena_half_width` with walls; free
space is polar angles (corner_angle - pi, pi); S* is the wedge [0, corner_angle].
`corner_env.geometry` has the helpers (polar angle, obstacle and S* tests, the bisector reflection,
the bar).

The agents are points, as in the paper, so every place of free space, the corner and the edges
included, is reachable and the game's value t_f* is what the best evader gets here (up to one step
of `dt`). pymunk holds the obstacle, the walls and the agents' kinematic bodies. Each step it casts
every agent's move as a segment query against the obstacle and the walls: continuous collision
detection, so nothing tunnels through the corner's tip, as a discrete contact solver lets thin or
fast things do. An agent that runs into a surface stops `CONTACT_GAP` in front of it and slides
along it without friction for the rest of its move; one `space.step(dt)` then moves the bodies
there. The agents pass through each other. Line of sight is a pymunk segment query between the
two agents against the obstacle alone. A sight line that only touches the corner, or passes into
the obstacle by no more than `LOS_TOLERANCE`, counts as visible: the query runs against the
obstacle shrunk by that much. An agent sliding along an edge (CONTACT_GAP from it) is therefore
hidden from every point on the far side of the edge's line, and seen from everywhere else.

## Action Space

Each agent: `Box(-1, 1, (2,), float32)`, its velocity as a fraction of its top speed
(`pursuer_speed`, `evader_speed`); the agent moves with that velocity for `dt` seconds. A command
longer than 1 is scaled back to length 1, so any direction gets the full top speed. A non-finite
value, a shape other than (2,), a missing or unknown agent raise `ValueError` naming the agent, and
leave the game untouched.

## Observation Space

Both agents get the same observation, a `Box` of shape (10,), float32 (the game is fully
observed). `state()` returns it too. `decode_observation` turns it back into world coordinates.

| Index | Observation                                   | Min  | Max |
|-------|-----------------------------------------------|------|-----|
| 0, 1  | pursuer position x, y / arena_half_width      | -1   | 1   |
| 2, 3  | evader position x, y / arena_half_width       | -1   | 1   |
| 4, 5  | pursuer start position x, y / arena_half_width| -1   | 1   |
| 6, 7  | evader start position x, y / arena_half_width | -1   | 1   |
| 8     | elapsed time / horizon                        | 0    | 1   |
| 9     | line of sight: 1.0 visible, 0.0 not           | 0    | 1   |

The start positions are there because the evader's reachable set (a disc of radius
evader_speed * t about its start) is what a guaranteed-tracking pursuer must keep in view.

## Rewards

Zero-sum; they measure the paper's objective, the tracking time. The pursuer gets `+dt` for each
step after which it still sees the evader, and when it enters S* the rest of the horizon at once
(`(max_cycles - steps before this one) * dt`: from S* it would see the evader forever); the evader
gets the negative. A pursuer's episode return is therefore its tracking time within the horizon.

## Starting State

`reset(options={"pursuer": (x, y), "evader": (x, y)})` starts from the given world positions
(either or both; other keys are ignored). Without them (or for the one left out) a seeded random
start: distance from the corner uniform in `pursuer_distance` / `evader_distance`, polar angle
uniform over free space (for the pursuer, over free space outside S*), redrawn until the two
agents see each other. A given position in the obstacle (its edges and the corner included),
outside the arena, or not in sight of the other agent raises `ValueError` saying which.

## Episode End

- Termination: the line of sight breaks (outcome `"escaped"`; that step's reward is 0).
- Termination: the pursuer enters S* (outcome `"pursuer_in_star"`), when `terminate_in_star`.
- Truncation: `max_cycles` steps have passed, i.e. the horizon `max_cycles * dt` seconds
  (outcome `"timeout"`). A termination on the last step is reported as a termination.

Both agents end together and `agents` becomes empty. `infos[agent]` holds `"los"` (bool), `"time"`
(seconds elapsed), `"outcome"` (None while the game runs), `"pursuer_position"` and
`"evader_position"` (world coordinates, tuples of floats).

## Arguments

`corner_angle` (radians, in (0, pi), default pi / 2), `pursuer_speed` (1.0), `evader_speed` (0.6),
`dt` (seconds per step, 0.05), `max_cycles` (400 steps, i.e. 20 s), `arena_half_width` (10.0),
`terminate_in_star` (True), `pursuer_distance` and `evader_distance` ((1.0, 6.0)), `render_mode`
(None, "human" or "rgb_array"). They are validated by `GameConfig`, available as `env.config`.

>>> from corner_env import parallel_env
>>> env = parallel_env(corner_angle=2.0, max_cycles=100)
>>> observations, infos = env.reset(seed=0, options={"pursuer": (3.0, -1.0), "evader": (-2.0, 2.0)})
>>> observations["pursuer"].shape, infos["pursuer"]["los"]
((10,), True)
>>> actions = {"pursuer": [0.0, 1.0], "evader": [-1.0, 0.0]}
>>> observations, rewards, terminations, truncations, infos = env.step(actions)
>>> round(rewards["pursuer"], 3), round(rewards["evader"], 3), infos["pursuer"]["outcome"]
(0.05, -0.05, None)

## Version History

- v1: the agents are points moved by pymunk's segment casts. v0's agents were discs of radius
  0.05 under pymunk's contact solver: they could not get within a radius of the obstacle, so the
  evader's best attacks near the corner came late or not at all, and t_f* was out of its reach
  on most starts the evader can win.
- v0: initial release.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np
import pymunk
from gymnasium import logger, spaces
from gymnasium.error import DependencyNotInstalled
from gymnasium.utils import EzPickle, seeding
from numpy.typing import ArrayLike
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import parallel_to_aec

from corner_env import colours
from corner_env.config import GameConfig
from corner_env.geometry import (
    bar_angle,
    in_obstacle,
    in_star_region,
    polar_angle,
    reflect_across_bisector,
)

__all__ = [
    "LOS_TOLERANCE",
    "Observation",
    "decode_observation",
    "env",
    "parallel_env",
    "raw_env",
    "render_frame",
    "zoom_view",
]

PURSUER = "pursuer"
EVADER = "evader"
OBSERVATION_SIZE = 10  # entries, laid out as in the module docstring's table

LOS_TOLERANCE = 1e-6  # length units a sight line may cut into the obstacle and still count as clear
# Length units an agent keeps from a surface it runs into. A cast that starts on a surface has no
# defined normal in pymunk, so the next move must start off it; far below LOS_TOLERANCE, so that
# sliding along an edge changes no verdict of the sight line but the exact ones at the edge.
CONTACT_GAP = 1e-9
MAX_SLIDES = 3  # casts per move: into an edge, along it into a wall, along that into the next
WALL_THICKNESS = 1.0  # length units of the walls outside the arena
_ANY_SHAPE = pymunk.ShapeFilter()  # motion queries see every shape: the obstacle and the walls
MAX_START_DRAWS = 10_000  # random start candidates tried before giving up

WINDOW_SIZE = 640  # pixels, square render
DRAWN_AGENT_RADIUS = 6  # pixels; the agents are points, drawn as dots this size
LEGEND_HEIGHT = 160  # pixels at the top of a zoomed render kept clear of the agents for the legend
ZOOM_MARGIN = 0.75  # length units of free space around what a zoomed render frames
ZOOM_MIN_WIDTH = 3.0  # length units: a zoomed render never frames less than this, side to side
SCALE_BAR_PIXELS = 120  # the scale bar is the round length closest to this on screen

OUTCOME_ESCAPED = "escaped"
OUTCOME_PURSUER_IN_STAR = "pursuer_in_star"
OUTCOME_TIMEOUT = "timeout"


def env(**kwargs: Any) -> AECEnv:
    """The AEC form: `raw_env` through PettingZoo's standard conversion.

    `parallel_to_aec` adds the OrderEnforcingWrapper. No out-of-bounds wrapper: clipping or
    rejecting actions outside the box would contradict the documented scaling of long commands.
    """
    return parallel_to_aec(raw_env(**kwargs))


def parallel_env(**kwargs: Any) -> raw_env:
    """The parallel form (both agents act at once), the game's native one."""
    return raw_env(**kwargs)


class raw_env(ParallelEnv, EzPickle):
    """The corner tracking game as a PettingZoo ParallelEnv; see the module docstring."""

    metadata = {  # noqa: RUF012 (PettingZoo's convention: a plain class-level dict)
        "name": "corner_tracking_v1",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        corner_angle: float = math.pi / 2,
        pursuer_speed: float = 1.0,
        evader_speed: float = 0.6,
        dt: float = 0.05,
        max_cycles: int = 400,
        arena_half_width: float = 10.0,
        terminate_in_star: bool = True,
        pursuer_distance: tuple[float, float] = (1.0, 6.0),
        evader_distance: tuple[float, float] = (1.0, 6.0),
        render_mode: str | None = None,
    ) -> None:
        game = {
            "corner_angle": corner_angle,
            "pursuer_speed": pursuer_speed,
            "evader_speed": evader_speed,
            "dt": dt,
            "max_cycles": max_cycles,
            "arena_half_width": arena_half_width,
            "terminate_in_star": terminate_in_star,
            "pursuer_distance": pursuer_distance,
            "evader_distance": evader_distance,
        }
        EzPickle.__init__(self, **game, render_mode=render_mode)
        self._config = GameConfig(**game)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        # Real-time playback at this env's dt; a per-instance copy, the class dict stays as is.
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / dt))}

        self.possible_agents = [PURSUER, EVADER]
        self.agents: list[str] = []
        bounds_low = np.array([-1.0] * 8 + [0.0, 0.0], dtype=np.float32)
        bounds_high = np.ones(OBSERVATION_SIZE, dtype=np.float32)
        # One space object per agent, so that seeding one agent's space leaves the other's alone.
        self._observation_spaces = {
            agent: spaces.Box(bounds_low, bounds_high, dtype=np.float32)
            for agent in self.possible_agents
        }
        self._action_spaces = {
            agent: spaces.Box(-1.0, 1.0, (2,), dtype=np.float32) for agent in self.possible_agents
        }
        self.state_space = spaces.Box(bounds_low, bounds_high, dtype=np.float32)
        self._top_speed = {PURSUER: self._config.pursuer_speed, EVADER: self._config.evader_speed}

        self._sight_blocker = _sight_blocker(self._config)

        self.np_random, _ = seeding.np_random()
        self._space: pymunk.Space | None = None
        self._window: Any = None
        self._clock: Any = None
        self._font: Any = None

    @property
    def config(self) -> GameConfig:
        """The game's parameters."""
        return self._config

    @property
    def max_cycles(self) -> int:
        """Steps until truncation; settable (PettingZoo's test utilities set it)."""
        return self._config.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        self._config = replace(self._config, max_cycles=value)
        # Keep pickles faithful: EzPickle rebuilds the env from these arguments.
        self._ezpickle_kwargs["max_cycles"] = self._config.max_cycles

    def observation_space(self, agent: str) -> spaces.Box:
        """The (cached) observation space of `agent`; the same layout for both agents."""
        return self._observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The (cached) action space of `agent`: a velocity as a fraction of top speed."""
        return self._action_spaces[self._check_agent(agent)]

    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; `options` may fix the start positions (see the module docstring)."""
        given = self._given_starts(options)  # validated before anything changes
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        pursuer_start, evader_start = self._draw_starts(*given)

        self._space, self._pursuer_body, self._evader_body = _build_space(
            self._config, pursuer_start, evader_start
        )
        self.agents = self.possible_agents[:]
        self._steps = 0
        self._outcome: str | None = None
        self._los = True
        self._pursuer = pursuer_start
        self._evader = self._evader_start = evader_start
        scale = 1.0 / self._config.arena_half_width
        self._start_entries = (
            pursuer_start[0] * scale,
            pursuer_start[1] * scale,
            evader_start[0] * scale,
            evader_start[1] * scale,
        )
        self._trails: tuple[list[tuple[float, float]], list[tuple[float, float]]] = (
            [pursuer_start],
            [evader_start],
        )

        return self._observe()

    def step(
        self, actions: Mapping[str, ArrayLike]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Move both agents for dt seconds with the commanded velocities and score the step."""
        if self._space is None:
            raise ValueError("call reset() before step()")
        if not self.agents:
            raise ValueError(f"the episode is over ({self._outcome}); call reset() first")
        if not isinstance(actions, Mapping):
            raise ValueError(
                f"actions must be a dict {{agent: action}} for {self.agents}, got {actions!r}"
            )
        if len(actions) != 2 or PURSUER not in actions or EVADER not in actions:
            self._reject_agent_set(actions)
        # Both commands are checked before either is applied, so a bad one leaves no trace.
        pvx, pvy = _velocity(PURSUER, actions[PURSUER], self._top_speed[PURSUER])
        evx, evy = _velocity(EVADER, actions[EVADER], self._top_speed[EVADER])

        dt = self._config.dt
        for body, (x, y), vx, vy in (
            (self._pursuer_body, self._pursuer, pvx, pvy),
            (self._evader_body, self._evader, evx, evy),
        ):
            end_x, end_y = _slide(self._space, x, y, vx * dt, vy * dt)
            body.velocity = ((end_x - x) / dt, (end_y - y) / dt)
        self._space.step(dt)
        self._steps += 1
        px, py = self._pursuer = tuple(self._pursuer_body.position)
        self._evader = tuple(self._evader_body.position)
        config = self._config

        self._los = los = self._sees(self._pursuer, self._evader)
        terminated = truncated = False
        if not los:
            reward = 0.0
            terminated = True
            self._outcome = OUTCOME_ESCAPED
        elif config.terminate_in_star and in_star_region(px, py, config.corner_angle):
            # This step's dt plus the rest of the horizon: from S* the evader is seen forever.
            reward = (config.max_cycles - self._steps + 1) * config.dt
            terminated = True
            self._outcome = OUTCOME_PURSUER_IN_STAR
        else:
            reward = config.dt
            if self._steps >= config.max_cycles:
                truncated = True
                self._outcome = OUTCOME_TIMEOUT
        if terminated or truncated:
            self.agents = []
        if self.render_mode is not None:
            self._trails[0].append(self._pursuer)
            self._trails[1].append(self._evader)

        observations, infos = self._observe()
        return (
            observations,
            {PURSUER: reward, EVADER: 0.0 - reward},  # 0.0 - 0.0 is 0.0, not -0.0
            {PURSUER: terminated, EVADER: terminated},
            {PURSUER: truncated, EVADER: truncated},
            infos,
        )

    def render(self) -> np.ndarray | None:
        """Draw the game: an RGB array (H, W, 3) of uint8, or a window frame in "human" mode."""
        if self.render_mode is None:
            logger.warn("render() was called without a render_mode; pass render_mode to the env")
            return None
        if self._space is None:
            raise ValueError("call reset() before render()")
        pygame = _pygame()
        canvas = _canvas(pygame, self, _arena_view(self._config))
        if self.render_mode == "rgb_array":
            return np.ascontiguousarray(np.transpose(pygame.surfarray.array3d(canvas), (1, 0, 2)))
        if self._window is None:
            pygame.display.init()
            pygame.display.set_caption("corner tracking")
            self._window = pygame.display.set_mode((WINDOW_SIZE, WINDOW_SIZE))
            self._clock = pygame.time.Clock()
        self._window.blit(canvas, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the render window, if one is open."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None
            self._clock = None

    def state(self) -> np.ndarray:
        """The global state; the game is fully observed, so it is the observation vector."""
        if self._space is None:
            raise ValueError("call reset() before state()")
        return self._observation()

    def _observe(self) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Both agents' observations and infos after a reset or a step (drawing in "human")."""
        observation = self._observation()
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return (
            {PURSUER: observation, EVADER: observation.copy()},
            {PURSUER: info, EVADER: dict(info)},
        )

    def _observation(self) -> np.ndarray:
        scale = 1.0 / self._config.arena_half_width
        return np.array(
            (
                self._pursuer[0] * scale,
                self._pursuer[1] * scale,
                self._evader[0] * scale,
                self._evader[1] * scale,
                *self._start_entries,
                self._steps / self._config.max_cycles,
                1.0 if self._los else 0.0,
            ),
            dtype=np.float32,
        )

    def _info(self) -> dict[str, Any]:
        return {
            "los": self._los,
            "time": self._steps * self._config.dt,
            "outcome": self._outcome,
            "pursuer_position": self._pursuer,
            "evader_position": self._evader,
        }

    def _check_agent(self, agent: str) -> str:
        if agent not in self._top_speed:
            raise ValueError(f"agent must be one of {self.possible_agents}, got {agent!r}")
        return agent

    def _reject_agent_set(self, actions: Mapping[str, Any]) -> None:
        for agent in self.possible_agents:
            if agent not in actions:
                raise ValueError(f"actions has no action for agent {agent!r}")
        unknown = sorted(str(key) for key in actions if key not in self._top_speed)
        raise ValueError(f"actions names unknown agents {unknown}; agents are {self.agents}")

    def _given_starts(
        self, options: Mapping[str, Any] | None
    ) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
        if options is None:
            return None, None
        if not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict or None, got {options!r}")
        pursuer = self._given_position(PURSUER, options.get(PURSUER))
        evader = self._given_position(EVADER, options.get(EVADER))
        if pursuer is not None and evader is not None and not self._sees(pursuer, evader):
            raise ValueError(
                f"options: pursuer {pursuer} and evader {evader} do not see each other "
                "(the obstacle blocks the line between them)"
            )
        return pursuer, evader

    def _given_position(self, agent: str, value: Any) -> tuple[float, float] | None:
        if value is None:
            return None
        try:
            x, y = (float(entry) for entry in np.asarray(value, dtype=float).reshape(2))
        except (TypeError, ValueError):
            raise ValueError(
                f"options[{agent!r}] must be a pair of numbers (x, y), got {value!r}"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"options[{agent!r}] must be finite, got {value!r}")
        half = self._config.arena_half_width
        if abs(x) > half or abs(y) > half:
            raise ValueError(
                f"options[{agent!r}] = ({x}, {y}) is outside the arena: it needs "
                f"|x| and |y| <= arena_half_width = {half}"
            )
        if in_obstacle(x, y, self._config.corner_angle):
            raise ValueError(
                f"options[{agent!r}] = ({x}, {y}) is in the obstacle (polar angles "
                "[pi, pi + corner_angle], its edges and the corner included)"
            )
        return (x, y)

    def _draw_starts(
        self, pursuer: tuple[float, float] | None, evader: tuple[float, float] | None
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        if pursuer is not None and evader is not None:
            return pursuer, evader
        config = self._config
        for _ in range(MAX_START_DRAWS):
            candidate_pursuer = (
                pursuer
                if pursuer is not None
                else self._draw_position(config.pursuer_distance, True)
            )
            candidate_evader = (
                evader if evader is not None else self._draw_position(config.evader_distance, False)
            )
            if candidate_pursuer is None or candidate_evader is None:
                continue
            if self._sees(candidate_pursuer, candidate_evader):
                return candidate_pursuer, candidate_evader
        raise ValueError(
            f"no random start found in {MAX_START_DRAWS} draws of pursuer_distance = "
            f"{config.pursuer_distance} and evader_distance = {config.evader_distance}: no pair "
            "saw each other; widen them or give starts in reset options"
        )

    def _draw_position(
        self, distance: tuple[float, float], outside_star: bool
    ) -> tuple[float, float] | None:
        """One candidate start, or None where it fell in the obstacle or, for the pursuer, in S*."""
        xy = draw_positions(self.np_random, self._config.corner_angle, distance, 1, outside_star)
        return (float(xy[0, 0]), float(xy[0, 1])) if len(xy) else None

    def _sees(self, pursuer: tuple[float, float], evader: tuple[float, float]) -> bool:
        return self._sight_blocker.segment_query(pursuer, evader) is None

    def _frame(self) -> _Frame:
        return _Frame(
            config=self._config,
            pursuer=self._pursuer,
            evader=self._evader,
            pursuer_trail=self._trails[0],
            evader_trail=self._trails[1],
            evader_start=self._evader_start,
            time=self._steps * self._config.dt,
            los=self._los,
            outcome=self._outcome,
        )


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


def draw_positions(
    rng: np.random.Generator,
    corner_angle: float,
    distance: tuple[float, float],
    n: int,
    outside_star: bool,
) -> np.ndarray:
    """n candidate starts of the env's distribution (see Starting State), as an (m, 2) array.

    Distance from the corner uniform in `distance`, polar angle uniform over free space (outside
    S* when `outside_star`: the wedges (alpha - pi, 0) and (alpha, pi), both pi - alpha wide, laid
    end to end). Candidates in the obstacle (only its edges can be drawn), or in S* when
    `outside_star`, are dropped, so m <= n. Batch samplers (training's winnable starts) use it too.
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
    keep = ~in_obstacle(xy[:, 0], xy[:, 1], corner_angle)
    if outside_star:
        keep &= ~in_star_region(xy[:, 0], xy[:, 1], corner_angle)
    return xy[keep]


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
    positions = entries[:8].reshape(4, 2) * config.arena_half_width
    return Observation(
        pursuer=positions[0],
        evader=positions[1],
        pursuer_start=positions[2],
        evader_start=positions[3],
        time=float(entries[8]) * config.horizon,
        los=bool(entries[9] > 0.5),
    )


def _velocity(agent: str, action: ArrayLike, top_speed: float) -> tuple[float, float]:
    """The velocity an action commands: a fraction of top speed, longer than 1 scaled to 1."""
    try:
        command = np.asarray(action)
        if command.shape == (2,):
            first, second = command.tolist()
            x, y = float(first), float(second)
    except (TypeError, ValueError):  # ragged sequences, strings, complex numbers, ...
        raise ValueError(f"action for {agent!r} must be 2 numbers, got {action!r}") from None
    if command.shape != (2,):
        raise ValueError(f"action for {agent!r} must have shape (2,), got shape {command.shape}")
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"action for {agent!r} must be finite, got {action!r}")
    length_squared = x * x + y * y
    if length_squared > 1.0:
        shrink = 1.0 / math.sqrt(length_squared)
        x *= shrink
        y *= shrink
    return top_speed * x, top_speed * y


def _wedge_vertices(
    corner_angle: float, half_width: float, apex: tuple[float, float] = (0.0, 0.0)
) -> list[tuple[float, float]]:
    """The obstacle wedge with its apex at `apex`, clipped to a square of `half_width`."""

    def ray_to_square(angle: float) -> tuple[float, float]:
        c, s = math.cos(angle), math.sin(angle)
        reach = half_width / max(abs(c), abs(s))
        return (reach * c, reach * s)

    start, end = math.pi, math.pi + corner_angle
    corners = [
        (-half_width, -half_width, 1.25 * math.pi),
        (half_width, -half_width, 1.75 * math.pi),
    ]
    inner = [(x, y) for x, y, angle in corners if start < angle < end]
    vertices = [(0.0, 0.0), ray_to_square(start), *inner, ray_to_square(end)]
    return [(x + apex[0], y + apex[1]) for x, y in vertices]


def _sight_blocker(config: GameConfig) -> pymunk.Poly:
    """The obstacle, shrunk by LOS_TOLERANCE, as a shape to segment-query the sight line against.

    Moving the apex inward along the obstacle's bisector by LOS_TOLERANCE / sin(corner_angle / 2)
    moves both edges inward by LOS_TOLERANCE, so a sight line through the corner, or grazing an
    edge, misses it. It lives outside the physics space: nothing collides with it, and querying
    the shape itself needs no collision filter.
    """
    alpha = config.corner_angle
    shift = LOS_TOLERANCE / math.sin(alpha / 2.0)
    bisector = math.pi + alpha / 2.0
    apex = (shift * math.cos(bisector), shift * math.sin(bisector))
    reach = config.arena_half_width + WALL_THICKNESS
    shape = pymunk.Poly(
        pymunk.Body(body_type=pymunk.Body.STATIC), _wedge_vertices(alpha, reach, apex)
    )
    shape.cache_bb()  # a shape outside a space must place its vertices itself
    return shape


def _build_space(
    config: GameConfig,
    pursuer_start: tuple[float, float],
    evader_start: tuple[float, float],
) -> tuple[pymunk.Space, pymunk.Body, pymunk.Body]:
    """A fresh physics world: the obstacle, the walls and the two agents' bodies at their starts.

    The bodies are kinematic and have no shapes: `_slide` decides where they go, so pymunk's
    contact solver has nothing to do, and the agents pass through each other.
    """
    space = pymunk.Space()
    half, thick = config.arena_half_width, WALL_THICKNESS
    shapes = [pymunk.Poly(space.static_body, _wedge_vertices(config.corner_angle, half + thick))]
    for left, bottom, right, top in (
        (-half - thick, -half - thick, -half, half + thick),
        (half, -half - thick, half + thick, half + thick),
        (-half - thick, -half - thick, half + thick, -half),
        (-half - thick, half, half + thick, half + thick),
    ):
        wall = pymunk.BB(left, bottom, right, top)
        shapes.append(pymunk.Poly.create_box_bb(space.static_body, wall))
    bodies = []
    for start in (pursuer_start, evader_start):
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = start
        bodies.append(body)
    space.add(*bodies, *shapes)
    return space, bodies[0], bodies[1]


def _slide(space: pymunk.Space, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
    """Where a point agent at (x, y) ends when it tries to move by (dx, dy).

    The move is cast as a segment query against the obstacle and the walls (the only shapes in
    the space). At the first surface hit the agent stops CONTACT_GAP in front of it, drops the
    part of the rest of its move that points into the surface, and goes on along it: frictionless
    sliding, one cast per surface met. A cast misses a crossing shallower than pymunk's rounding
    (about 1e-12); a point query then sets such an end back CONTACT_GAP outside. Where two
    surfaces meet (the obstacle's tip, an arena corner) pymunk's normals can be undefined; a
    move whose end cannot be shown clear of every shape is not made (the agent stays put).
    """
    start = (x, y)
    for _ in range(MAX_SLIDES):
        hit = space.segment_query_first((x, y), (x + dx, y + dy), 0.0, _ANY_SHAPE)
        if hit is None:
            x, y = x + dx, y + dy
            break
        (nx, ny), (hx, hy) = hit.normal, hit.point
        if not (math.isfinite(nx) and math.isfinite(ny)):  # the cast began on a surface
            break
        rest_x, rest_y = x + dx - hx, y + dy - hy
        into = min(0.0, rest_x * nx + rest_y * ny)
        x, y = hx + CONTACT_GAP * nx, hy + CONTACT_GAP * ny
        dx, dy = rest_x - into * nx, rest_y - into * ny
    nearest = space.point_query_nearest((x, y), CONTACT_GAP, _ANY_SHAPE)
    if nearest is not None:
        # The gradient points out of the shape; the nearest point itself is NaN on its surface.
        push = CONTACT_GAP - nearest.distance
        x, y = x + push * nearest.gradient.x, y + push * nearest.gradient.y
        clear = math.isfinite(x) and math.isfinite(y)
        if not clear or space.point_query_nearest((x, y), 0.5 * CONTACT_GAP, _ANY_SHAPE):
            return start
    return x, y


class _Frame(NamedTuple):
    """What one rendered frame shows."""

    config: GameConfig
    pursuer: tuple[float, float]
    evader: tuple[float, float]
    pursuer_trail: list[tuple[float, float]]
    evader_trail: list[tuple[float, float]]
    evader_start: tuple[float, float]
    time: float
    los: bool
    outcome: str | None


class RenderView(NamedTuple):
    """The part of the plane a render shows: its left and top edges (world units) and its scale."""

    left: float
    top: float
    pixels_per_unit: float


# The render's colours by what they show (`corner_env.colours` holds them for every picture).
_COLOURS = {
    "background": colours.BACKGROUND,
    "star": colours.STAR,
    "obstacle": colours.OBSTACLE,
    "disc_fill": (*colours.DISC_EDGE, colours.DISC_FILL_ALPHA),
    "disc_edge": colours.DISC_EDGE,
    "bar": colours.BAR,
    "sight": colours.SIGHT,
    "blocked": colours.BLOCKED,
    "pursuer": colours.PURSUER,
    "evader": colours.EVADER,
    "pursuer_trail": colours.PURSUER_TRAIL,
    "evader_trail": colours.EVADER_TRAIL,
    "text": colours.TEXT,
}

_LEGEND = (
    ("pursuer", "pursuer (dot: now, ring: start)"),
    ("evader", "evader (dot: now, ring: start)"),
    ("star", "star region S*"),
    ("disc_edge", "evader's reachable disc"),
    ("bar", "bar: stay on S*'s side of it"),
    ("sight", "line of sight (red: broken)"),
)


def render_frame(game: raw_env, view: RenderView | None = None) -> np.ndarray:
    """The game drawn as `render()` draws it, an RGB array (H, W, 3) of uint8, in any render_mode.

    `view` is the part of the plane shown: the whole arena by default, as `render()` shows it, or
    `zoom_view(game)` for the place where the agents are. The env must have a render_mode: only
    then does it keep the agents' trails.
    """
    if not isinstance(game, raw_env):
        raise TypeError(f"game must be a corner_env raw_env (parallel_env()), got {type(game)}")
    if view is not None and not isinstance(view, RenderView):
        raise TypeError(f"view must be None or a RenderView (see zoom_view), got {type(view)}")
    if game.render_mode is None:
        raise ValueError('render_frame needs an env made with render_mode="rgb_array" or "human"')
    if game._space is None:
        raise ValueError("call reset() before render_frame()")
    pygame = _pygame()
    canvas = _canvas(pygame, game, view or _arena_view(game.config))
    return np.ascontiguousarray(np.transpose(pygame.surfarray.array3d(canvas), (1, 0, 2)))


def zoom_view(game: raw_env) -> RenderView:
    """A view framing the corner, the evader's start and both agents' trails so far.

    ZOOM_MARGIN of free space is kept around them, at least ZOOM_MIN_WIDTH is shown, and the top
    LEGEND_HEIGHT pixels stay clear of them for the legend. Taken at the end of an episode it
    frames the whole episode (`corner_env.play` replays the episode in it).
    """
    if not isinstance(game, raw_env):
        raise TypeError(f"game must be a corner_env raw_env (parallel_env()), got {type(game)}")
    if game._space is None:
        raise ValueError("call reset() before zoom_view()")
    frame = game._frame()
    points = np.array([(0.0, 0.0), frame.evader_start, *frame.pursuer_trail, *frame.evader_trail])
    half = frame.config.arena_half_width
    low = np.clip(points.min(axis=0) - ZOOM_MARGIN, -half, half)
    high = np.clip(points.max(axis=0) + ZOOM_MARGIN, -half, half)
    centre = 0.5 * (low + high)
    size = np.maximum(high - low, ZOOM_MIN_WIDTH)
    below_legend = WINDOW_SIZE - LEGEND_HEIGHT
    scale = min(WINDOW_SIZE / size[0], below_legend / size[1])
    return RenderView(
        left=float(centre[0] - 0.5 * WINDOW_SIZE / scale),
        top=float(centre[1] + (LEGEND_HEIGHT + 0.5 * below_legend) / scale),
        pixels_per_unit=float(scale),
    )


def _arena_view(config: GameConfig) -> RenderView:
    half = config.arena_half_width
    return RenderView(-half, half, WINDOW_SIZE / (2.0 * half))


def _pygame() -> Any:
    try:
        import pygame
    except ImportError as exc:
        raise DependencyNotInstalled(
            'pygame-ce is not installed; run `pip install "corner-tracking[render]"`'
        ) from exc
    return pygame


def _canvas(pygame: Any, game: raw_env, view: RenderView) -> Any:
    if game._font is None:
        pygame.font.init()
        game._font = pygame.font.Font(None, 22)
    canvas = pygame.Surface((WINDOW_SIZE, WINDOW_SIZE))
    _draw_game(pygame, canvas, game._font, game._frame(), view)
    return canvas


def _draw_game(pygame: Any, canvas: Any, font: Any, frame: _Frame, view: RenderView) -> None:
    """Draw S*, the reachable disc, the bar, the obstacle, the sight line, trails and agents."""
    config = frame.config
    alpha, half = config.corner_angle, config.arena_half_width
    scale = view.pixels_per_unit
    far = 2.0 * half  # past the edge of any view: wedges and the bar drawn this long leave it

    def to_screen(point: tuple[float, float]) -> tuple[float, float]:
        return ((point[0] - view.left) * scale, (view.top - point[1]) * scale)

    canvas.fill(_COLOURS["background"])
    star = [(-x, -y) for x, y in _wedge_vertices(alpha, far)]  # S* is the obstacle turned
    pygame.draw.polygon(canvas, _COLOURS["star"], [to_screen(v) for v in star])

    reach = config.evader_speed * frame.time * scale
    centre = to_screen(frame.evader_start)
    if reach >= 1.0:
        overlay = pygame.Surface((WINDOW_SIZE, WINDOW_SIZE), pygame.SRCALPHA)
        pygame.draw.circle(overlay, _COLOURS["disc_fill"], centre, reach)
        canvas.blit(overlay, (0, 0))
        pygame.draw.circle(canvas, _COLOURS["disc_edge"], centre, reach, width=2)

    direction = _bar_direction(frame)
    if direction is not None:
        ends = [
            (far * direction[0], far * direction[1]),
            (-far * direction[0], -far * direction[1]),
        ]
        pygame.draw.line(canvas, _COLOURS["bar"], to_screen(ends[0]), to_screen(ends[1]), width=3)

    # The obstacle goes over the disc and the bar: both are only meaningful in free space.
    pygame.draw.polygon(
        canvas, _COLOURS["obstacle"], [to_screen(v) for v in _wedge_vertices(alpha, far)]
    )

    sight = _COLOURS["sight"] if frame.los else _COLOURS["blocked"]
    pygame.draw.line(canvas, sight, to_screen(frame.pursuer), to_screen(frame.evader), width=2)
    for trail, colour in (
        (frame.pursuer_trail, _COLOURS["pursuer_trail"]),
        (frame.evader_trail, _COLOURS["evader_trail"]),
    ):
        if len(trail) > 1:
            pygame.draw.lines(canvas, colour, False, [to_screen(p) for p in trail], width=2)
        pygame.draw.circle(canvas, colour, to_screen(trail[0]), DRAWN_AGENT_RADIUS, width=2)
    pygame.draw.circle(canvas, _COLOURS["pursuer"], to_screen(frame.pursuer), DRAWN_AGENT_RADIUS)
    pygame.draw.circle(canvas, _COLOURS["evader"], to_screen(frame.evader), DRAWN_AGENT_RADIUS)

    # A zoomed view can reach past the arena: the walls there are as solid as the obstacle.
    left, top = to_screen((-half, half))
    right, bottom = to_screen((half, -half))
    for x0, y0, x1, y1 in (
        (0, 0, left, WINDOW_SIZE),
        (right, 0, WINDOW_SIZE, WINDOW_SIZE),
        (0, 0, WINDOW_SIZE, top),
        (0, bottom, WINDOW_SIZE, WINDOW_SIZE),
    ):
        if x1 - x0 >= 1.0 and y1 - y0 >= 1.0:
            pygame.draw.rect(canvas, _COLOURS["obstacle"], pygame.Rect(x0, y0, x1 - x0, y1 - y0))

    status = "in sight" if frame.los else "out of sight"
    text = f"t = {frame.time:5.2f} s / {config.horizon:.2f} s   {status}"
    if frame.outcome is not None:
        text += f"   outcome: {frame.outcome}"
    canvas.blit(font.render(text, True, _COLOURS["text"]), (10, 10))
    for row, (colour, label) in enumerate(_LEGEND):
        y = 40 + 20 * row
        pygame.draw.line(canvas, _COLOURS[colour], (12, y), (36, y), width=4)
        canvas.blit(font.render(label, True, _COLOURS["text"]), (44, y - 7))
    _draw_scale_bar(pygame, canvas, font, scale)


def _draw_scale_bar(pygame: Any, canvas: Any, font: Any, scale: float) -> None:
    """A round length (1, 2 or 5 times a power of ten) near SCALE_BAR_PIXELS long, bottom left,
    on a patch of background so that it reads over the obstacle as well as over free space."""
    target = SCALE_BAR_PIXELS / scale
    power = 10.0 ** math.floor(math.log10(target))
    length = min((m * power for m in (1.0, 2.0, 5.0, 10.0)), key=lambda v: abs(v - target))
    pixels = length * scale
    label = font.render(
        f"{length:g} length unit{'' if length == 1 else 's'}", True, _COLOURS["text"]
    )
    width = max(pixels, label.get_width()) + 16
    box = pygame.Rect(8, WINDOW_SIZE - 48, width, 40)
    pygame.draw.rect(canvas, _COLOURS["background"], box)
    y = WINDOW_SIZE - 16
    x0, x1 = 16, 16 + pixels
    pygame.draw.line(canvas, _COLOURS["text"], (x0, y), (x1, y), width=3)
    for x in (x0, x1):
        pygame.draw.line(canvas, _COLOURS["text"], (x, y - 6), (x, y + 6), width=2)
    canvas.blit(label, (x0, WINDOW_SIZE - 42))


def _bar_direction(frame: _Frame) -> tuple[float, float] | None:
    """Unit vector along the bar the pursuer must stay ahead of; None once the pursuer is in S*,
    or once the reachable disc covers the corner: then no place outside S* keeps it all in sight
    and the bar no longer marks anything."""
    alpha = frame.config.corner_angle
    pursuer_angle = float(polar_angle(frame.pursuer[0], frame.pursuer[1], alpha))
    if 0.0 <= pursuer_angle <= alpha:
        return None
    if frame.config.evader_speed * frame.time >= math.hypot(*frame.evader_start):
        return None
    if pursuer_angle < 0.0:  # lower component: the bar as the paper states it
        angle = float(bar_angle(frame.evader_start, frame.time, frame.config.evader_speed, alpha))
    else:  # upper component: solve in the mirror image, then mirror the bar back
        mirrored = reflect_across_bisector(frame.evader_start, alpha)
        angle = alpha - float(bar_angle(mirrored, frame.time, frame.config.evader_speed, alpha))
    return (math.cos(angle), math.sin(angle))
