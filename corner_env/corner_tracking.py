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
of `dt`). pymunk holds the obstacle and the walls (in its own units, PYMUNK_SCALE = 2**20 per
length unit: its polygon queries ignore crossings shallower than 1e-5 of its units). Each step it
casts every agent's move as a segment query against the obstacle and the walls: continuous collision
detection, so nothing tunnels through the corner's tip, as a discrete contact solver lets thin or
fast things do. An agent that runs into a surface stops `CONTACT_GAP` in front of it and slides
along it without friction for the rest of its move (`slide`, at most `MAX_SLIDES` surfaces a
step). Every place an agent stops is first checked to lie inside the arena and at least half of
CONTACT_GAP from every surface (a point less than CONTACT_GAP from one is pushed off it to
CONTACT_GAP); where no such place is found (in the pocket where an obstacle edge meets a wall at
an acute angle, the nudge off one surface can land in the other) the agent stays where the last
check passed. So for every configuration `GameConfig` accepts, however long a step
`top speed * dt` is, an agent never leaves the arena, never ends a step in the obstacle and never
ends one farther than `top speed * dt` (plus at most `3 * MAX_SLIDES * CONTACT_GAP`) from where it
began.
The agents pass through each other. Line of sight is a pymunk segment query between the
two agents against the obstacle alone. A sight line that only touches the corner, or passes into
the obstacle by no more than `LOS_TOLERANCE`, counts as visible: the query runs against the
obstacle shrunk by that much. An agent sliding along an edge (CONTACT_GAP from it) is therefore
hidden from every point on the far side of the edge's line, and seen from everywhere else.

## Action Space

Each agent: `Box(-1, 1, (2,), float32)`, its velocity as a fraction of its top speed
(`pursuer_speed`, `evader_speed`); the agent moves with that velocity for `dt` seconds. A command
longer than 1 is scaled back to length 1 (`scale_command`), so any direction, and any finite
length however large, gets the full top speed. An action is two finite real numbers: a list or
tuple of two, or a numeric array of shape (2,). Anything else (booleans, strings, None, a masked
array, another shape, a non-finite value), a missing or an unknown agent raises `ValueError`
naming the agent, and leaves the game untouched.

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
agents see each other. Every start, given or drawn, keeps `CONTACT_GAP` from the walls and the
obstacle, as the physics keeps every agent: a given position within CONTACT_GAP of the obstacle
(its edges and the corner included) or of a wall (on it or outside the arena), one that is not two
finite real numbers, or one not in sight of the other agent raises `ValueError` saying which.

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
  on most starts the evader can win. Since its first release it no longer lets a long step carry
  an agent through a wall (out of the arena, into the obstacle beyond), moves at full speed on a
  command too long to square, refuses starts within CONTACT_GAP of a wall (an agent started on an
  arena corner stayed there), scales pymunk's world so that its queries see crossings shallower
  than 1e-5, and validates every parameter's range; play away from walls and pockets is as
  before, up to rounding.
- v0: initial release.
"""

from __future__ import annotations

import math
import numbers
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
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from corner_env import colours
from corner_env.config import CONTACT_GAP, GameConfig
from corner_env.geometry import (
    bar_angle,
    distance_to_obstacle,
    in_obstacle,
    in_star_region,
    polar_angle,
    reflect_across_bisector,
)
from corner_env.rules import (
    EVADER,
    OUTCOMES,
    PURSUER,
    Observation,
    Role,
    check_role,
    decode_observation,
    encode_observation,
    in_star,
    is_terminated,
    is_truncated,
    observation_bounds,
    other_role,
    score_step,
)

__all__ = [
    "CONTACT_GAP",
    "LOS_TOLERANCE",
    "MAX_SLIDES",
    "Observation",
    "Role",
    "check_role",
    "decode_observation",
    "env",
    "other_role",
    "parallel_env",
    "raw_env",
    "render_frame",
    "scale_command",
    "slide",
    "start_problem",
    "zoom_view",
]

LOS_TOLERANCE = 1e-6  # length units a sight line may cut into the obstacle and still count as clear
# CONTACT_GAP (from corner_env.config, where the starts' rule needs it): length units an agent keeps
# from a surface it runs into.
MAX_SLIDES = 3  # casts per move: into an edge, along it into a wall, along that into the next
WALL_THICKNESS = 1.0  # length units of the walls outside the arena
# A cast longer than the diagonal of the walls' outer square certainly hits a wall before its end,
# so casts stop there: pymunk places a hit to about 1e-16 of the cast's length, and a cast of the
# longest move GameConfig allows (1e9) would miss CONTACT_GAP by far.
CAST_REACH = 3.0  # in units of (arena_half_width + WALL_THICKNESS); 2 sqrt 2 would do
# pymunk lengths per arena length unit. pymunk 7's polygon segment query skips every face that the
# segment crosses by less than 1e-5 of pymunk's units along the face's normal (Munk2D's
# cpPolyShape.c: `if (an - bn < 10e-6 && an - bn > -10e-6) continue;`): unscaled, a sight line
# cutting the obstacle 1e-5 deep, or a move 1e-5 into a wall, would pass unseen. Scaled by 2**20
# (exact in floating point) that blind spot shrinks to below 1e-11 arena units, under
# CONTACT_GAP and LOS_TOLERANCE.
PYMUNK_SCALE = 2.0**20
_ANY_SHAPE = pymunk.ShapeFilter()  # motion queries see every shape: the obstacle and the walls
MAX_START_DRAWS = 10_000  # random start candidates tried before giving up

WINDOW_SIZE = 640  # pixels, square render
DRAWN_AGENT_RADIUS = 6  # pixels; the agents are points, drawn as dots this size
LEGEND_HEIGHT = 160  # pixels at the top of a zoomed render kept clear of the agents for the legend
ZOOM_MARGIN = 0.75  # length units of free space around what a zoomed render frames
ZOOM_MIN_WIDTH = 3.0  # length units: a zoomed render never frames less than this, side to side
SCALE_BAR_PIXELS = 120  # the scale bar is the round length closest to this on screen


def env(**kwargs: Any) -> AECEnv:
    """The AEC form: `raw_env` through PettingZoo's conversion, each action checked as it comes.

    PettingZoo's `parallel_to_aec` holds the first agent's action until the last agent's step,
    so a bad one was refused only there (and then at every step until reset); `_AECGame`
    refuses it at the step that gives it, leaving the game as it was. The OrderEnforcingWrapper
    is the one `parallel_to_aec` adds. No out-of-bounds wrapper: clipping or rejecting actions
    outside the box would contradict the documented scaling of long commands.
    """
    return OrderEnforcingWrapper(_AECGame(raw_env(**kwargs)))


class _AECGame(parallel_to_aec_wrapper):
    """PettingZoo's parallel-to-AEC conversion; each live agent's action checked at its step."""

    def step(self, action: ArrayLike | None) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            _two_numbers(f"action for {agent!r}", action)  # raises before anything is stored
        super().step(action)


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
        bounds_low, bounds_high = observation_bounds()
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
        self._star_sin = math.sin(self._config.corner_angle)
        self._star_cos = math.cos(self._config.corner_angle)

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
        generator = self.np_random
        saved = generator.bit_generator.state
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        try:
            pursuer_start, evader_start = self._draw_starts(*given)
        except ValueError:  # no random start found: the env stays as it was, generator included
            self.np_random = generator
            generator.bit_generator.state = saved
            raise

        self._space = _build_space(self._config)
        self.agents = self.possible_agents[:]
        self._steps = 0
        self._outcome: str | None = None
        self._los = True
        self._pursuer = pursuer_start
        self._pursuer_start = pursuer_start
        self._evader = self._evader_start = evader_start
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
        commands = [
            scale_command(*_two_numbers(f"action for {agent!r}", actions[agent]))
            for agent in (PURSUER, EVADER)
        ]
        config = self._config
        ends = []
        for agent, (x, y), (cx, cy) in zip(
            (PURSUER, EVADER), (self._pursuer, self._evader), commands, strict=True
        ):
            reach = self._top_speed[agent] * config.dt
            ends.append(slide(self._space, config, x, y, cx * reach, cy * reach))
        self._steps += 1
        px, py = self._pursuer = ends[0]
        self._evader = ends[1]

        self._los = self._sees(self._pursuer, self._evader)
        reward, outcome = score_step(
            self._los,
            in_star(px, py, self._star_sin, self._star_cos),
            config.terminate_in_star,
            self._steps,
            config.max_cycles,
            config.dt,
        )
        self._outcome = OUTCOMES[outcome]
        terminated, truncated = is_terminated(outcome), is_truncated(outcome)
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

    def __getstate__(self) -> dict[str, Any]:
        """What a pickle or a deep copy keeps: the arguments, the generator and the episode.

        A copy rebuilt from the construction arguments alone (EzPickle's way) would start
        afresh; this one goes on with the episode (positions, starts, steps, agents, outcome,
        trails) and draws the same random starts next. pymunk's shapes are rebuilt from the
        configuration, a render window is not carried over.
        """
        state = EzPickle.__getstate__(self)
        state["np_random"] = self.np_random
        if self._space is not None:
            state["episode"] = {name: getattr(self, name) for name in _EPISODE_FIELDS}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild from the arguments (EzPickle), then restore the generator and the episode."""
        EzPickle.__setstate__(self, state)
        self.np_random = state["np_random"]
        if "episode" in state:
            self.__dict__.update(state["episode"])
            self._space = _build_space(self._config)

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
        return encode_observation(
            self._pursuer,
            self._evader,
            self._pursuer_start,
            self._evader_start,
            self._steps,
            self._los,
            self._config,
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
        x, y = _two_numbers(f"options[{agent!r}], a position (x, y),", value)
        problem = start_problem(x, y, self._config)
        if problem is not None:
            raise ValueError(f"options[{agent!r}] = ({x}, {y}) {problem}")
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
        """One candidate start, or None where it broke the starts' rule or (pursuer) lay in S*."""
        xy = draw_positions(self.np_random, self._config.corner_angle, distance, 1, outside_star)
        if not len(xy):
            return None
        x, y = float(xy[0, 0]), float(xy[0, 1])
        return (x, y) if start_problem(x, y, self._config) is None else None

    def _sees(self, pursuer: tuple[float, float], evader: tuple[float, float]) -> bool:
        blocked = self._sight_blocker.segment_query(_to_pymunk(*pursuer), _to_pymunk(*evader))
        return blocked is None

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


# What reset() sets and step() changes, the episode a pickle or a deep copy carries on.
_EPISODE_FIELDS = (
    "agents",
    "_steps",
    "_outcome",
    "_los",
    "_pursuer",
    "_evader",
    "_pursuer_start",
    "_evader_start",
    "_trails",
)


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
        keep &= ~in_star_region(xy[:, 0], xy[:, 1], corner_angle)
    return xy[keep]


def scale_command(x: float, y: float) -> tuple[float, float]:
    """A velocity command (fractions of top speed) scaled into the unit disc.

    A command longer than 1 keeps its direction at length 1. Dividing by the larger entry first
    keeps the squares inside `hypot` from overflowing, so every finite command, 1e300 long or
    not, gets the full top speed.
    """
    largest = max(abs(x), abs(y))
    if largest > 1.0:
        x, y = x / largest, y / largest
    length = math.hypot(x, y)
    if length > 1.0:
        x, y = x / length, y / length
    return x, y


def _two_numbers(name: str, value: object) -> tuple[float, float]:
    """`value` as two finite floats: an action or a start position; `name` says which, for errors.

    Two real numbers only: a list or tuple of two, or a numeric (integer or float) array of shape
    (2,). Booleans, strings, None, dicts, other objects, masked arrays (their mask would be
    ignored) and non-finite or overflowing values raise ValueError.
    """
    expected = f"{name} must be 2 finite real numbers (a list, tuple or array of shape (2,))"
    entries: Any = None
    if isinstance(value, list | tuple):
        if len(value) == 2 and all(
            isinstance(entry, numbers.Real) and not isinstance(entry, bool) for entry in value
        ):
            entries = value
    elif not (value is None or isinstance(value, str | bytes | Mapping | np.ma.MaskedArray)):
        try:
            array = np.asarray(value)
        except (TypeError, ValueError):
            array = np.asarray(None)
        if array.dtype.kind in "iuf" and array.shape == (2,):
            entries = array.tolist()
        elif array.dtype.kind in "iuf":
            raise ValueError(f"{expected}, got shape {array.shape}: {value!r}")
    if entries is None:
        raise ValueError(f"{expected}, got {value!r}")
    try:
        x, y = float(entries[0]), float(entries[1])
    except OverflowError:  # an integer beyond float's range, such as 10**400
        x = y = math.inf
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x, y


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
    vertices = [_to_pymunk(x, y) for x, y in _wedge_vertices(alpha, reach, apex)]
    shape = pymunk.Poly(pymunk.Body(body_type=pymunk.Body.STATIC), vertices)
    shape.cache_bb()  # a shape outside a space must place its vertices itself
    return shape


def _to_pymunk(x: float, y: float) -> tuple[float, float]:
    """World coordinates in pymunk's units (see PYMUNK_SCALE); exact, a power of two."""
    return (x * PYMUNK_SCALE, y * PYMUNK_SCALE)


def _build_space(config: GameConfig) -> pymunk.Space:
    """The physics world, in pymunk's units: the obstacle and the walls, static shapes.

    The agents have no bodies in it: `slide` decides where they go by casting against these
    shapes, so pymunk's contact solver has nothing to do, and the agents pass through each other.
    """
    space = pymunk.Space()
    half, thick = config.arena_half_width, WALL_THICKNESS
    wedge = _wedge_vertices(config.corner_angle, half + thick)
    shapes = [pymunk.Poly(space.static_body, [_to_pymunk(x, y) for x, y in wedge])]
    for left, bottom, right, top in (
        (-half - thick, -half - thick, -half, half + thick),
        (half, -half - thick, half + thick, half + thick),
        (-half - thick, -half - thick, half + thick, -half),
        (-half - thick, half, half + thick, half + thick),
    ):
        wall = pymunk.BB(*_to_pymunk(left, bottom), *_to_pymunk(right, top))
        shapes.append(pymunk.Poly.create_box_bb(space.static_body, wall))
    space.add(*shapes)
    return space


def slide(
    space: pymunk.Space, config: GameConfig, x: float, y: float, dx: float, dy: float
) -> tuple[float, float]:
    """Where a point agent at (x, y) ends when it tries to move by (dx, dy) in `space`.

    The move is cast as a segment query against the obstacle and the walls (the only shapes in
    the space), at most CAST_REACH * (arena_half_width + WALL_THICKNESS) long. At the first
    surface hit the agent stops CONTACT_GAP in front of it (along the surface's normal), drops the
    part of the rest of its move that points into the surface, and goes on along it: frictionless
    sliding, one cast per surface met, at most MAX_SLIDES. Each stop, and the end of a cast that
    hits nothing, goes through `_settle`; where that finds no clear place, the agent stays at the
    last stop that had one (at worst the leg's start). That happens within a few CONTACT_GAP of
    where an obstacle edge meets a wall at an acute angle, where the nudge off one surface lands
    in the other. (x, y) must itself be clear, as every start and every earlier end is. The end
    lies at most dx, dy's length plus 3 * MAX_SLIDES * CONTACT_GAP from (x, y).
    """
    reach = CAST_REACH * (config.arena_half_width + WALL_THICKNESS)
    for _ in range(MAX_SLIDES):
        length = math.hypot(dx, dy)
        if length == 0.0:
            break
        shorten = min(1.0, reach / length)
        hit = space.segment_query_first(
            _to_pymunk(x, y), _to_pymunk(x + dx * shorten, y + dy * shorten), 0.0, _ANY_SHAPE
        )
        if hit is None:
            end = _settle(space, config, x + dx, y + dy)
            if end is not None:
                x, y = end
            break
        (nx, ny), (hx, hy) = hit.normal, hit.point
        hx, hy = hx / PYMUNK_SCALE, hy / PYMUNK_SCALE
        stop = _settle(space, config, hx + CONTACT_GAP * nx, hy + CONTACT_GAP * ny)
        if stop is None:  # also a NaN normal
            break
        rest_x, rest_y = x + dx - hx, y + dy - hy
        into = min(0.0, rest_x * nx + rest_y * ny)
        x, y = stop
        dx, dy = rest_x - into * nx, rest_y - into * ny
    return x, y


def _settle(
    space: pymunk.Space, config: GameConfig, x: float, y: float
) -> tuple[float, float] | None:
    """(x, y) if an agent may stop there, else a place at most 2 CONTACT_GAP away, else None.

    An agent may stop inside the arena, at least half of CONTACT_GAP off every shape. A point
    nearer than that to one surface, or less than CONTACT_GAP inside it (a cast that just
    missed a crossing, a nudge off one surface towards another), is pushed along the nearest
    surface's outward gradient to CONTACT_GAP off it, and taken if that place is clear. pymunk's
    point query cannot tell a point beyond the walls' outer face from one in the arena, hence the
    arena test; NaN coordinates fail it.
    """
    probe = 0.5 * CONTACT_GAP * PYMUNK_SCALE
    half = config.arena_half_width
    nearest = space.point_query_nearest(_to_pymunk(x, y), probe, _ANY_SHAPE)
    if nearest is not None:
        depth = -nearest.distance / PYMUNK_SCALE  # positive inside the shape
        if depth > CONTACT_GAP:
            return None
        push = CONTACT_GAP + depth
        x, y = x + push * nearest.gradient.x, y + push * nearest.gradient.y
        if space.point_query_nearest(_to_pymunk(x, y), probe, _ANY_SHAPE) is not None:
            return None
    return (x, y) if max(abs(x), abs(y)) < half else None  # False for NaN too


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
    LEGEND_HEIGHT pixels stay clear of them for the legend; where that would show the arena
    smaller than `render()` does, the view is the whole arena. Taken at the end of an episode it
    frames the whole episode (`corner_env.play` replays the episode in it). The env must have a
    render_mode, as for `render_frame`: only then does it keep the trails.
    """
    if not isinstance(game, raw_env):
        raise TypeError(f"game must be a corner_env raw_env (parallel_env()), got {type(game)}")
    if game.render_mode is None:
        raise ValueError('zoom_view needs an env made with render_mode="rgb_array" or "human"')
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
    arena = _arena_view(frame.config)
    if scale <= arena.pixels_per_unit:  # the agents span the arena: zooming would shrink it
        return arena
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
