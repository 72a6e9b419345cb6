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
of `dt`). pymunk holds the obstacle and the walls (`corner_env.world`; in its own units,
PYMUNK_SCALE = 2**20 per length unit: its polygon queries ignore crossings shallower than 1e-5 of
its units). Each step it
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
two agents against the obstacle alone, and, where `sensing_range` is finite, their distance at
most that (`corner_env.rules.in_range`; infinite by default, the paper's game). A sight line
that only touches the corner, or passes into the obstacle by no more than `LOS_TOLERANCE`,
counts as visible: the query runs against the obstacle shrunk by that much. An agent sliding
along an edge (CONTACT_GAP from it) is therefore hidden from every point on the far side of the
edge's line, and seen from everywhere else.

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
observed). `state()` returns it too. `corner_env.rules` names the entries (`OBSERVATION_SIZE`,
`TIME`, `LOS`, ...), and its `decode_observation` turns one back into world coordinates.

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
`terminate_in_star` (True), `pursuer_distance` and `evader_distance` ((1.0, 6.0)),
`sensing_range` (math.inf), `render_mode` (None, "human" or "rgb_array"). The game's parameters
are `GameConfig`'s fields, given by name (the others keep GameConfig's defaults), validated by it
and available as `env.config`.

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
  before, up to rounding. `sensing_range` was added later: at its default (infinite) the game is
  the same, bit for bit.
- v0: initial release.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

import numpy as np
import pymunk
from gymnasium import logger, spaces
from gymnasium.utils import EzPickle, seeding
from numpy.typing import ArrayLike
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from corner_env.config import GameConfig
from corner_env.render import Frame, Window, _arena_view, draw
from corner_env.rules import (
    EVADER,
    OUTCOMES,
    PURSUER,
    encode_observation,
    in_range,
    in_star,
    is_terminated,
    is_truncated,
    observation_bounds,
    score_step,
    unseen_because,
)
from corner_env.starts import draw_start, start_problem
from corner_env.world import build_space, sees, sight_blocker, slide

__all__ = ["env", "parallel_env", "raw_env", "scale_command"]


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

    metadata: dict[str, Any] = {  # noqa: RUF012 (PettingZoo's convention: a plain class-level dict)
        "name": "corner_tracking_v1",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(self, *, render_mode: str | None = None, **game: Any) -> None:
        """`game`: `GameConfig`'s fields by name (the module docstring's Arguments), the others
        at GameConfig's defaults."""
        EzPickle.__init__(self, **game, render_mode=render_mode)
        self._config = GameConfig.from_arguments(game)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        # Real-time playback at this env's dt; a per-instance copy, the class dict stays as is.
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self._config.dt))}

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

        self._sight_blocker = sight_blocker(self._config)

        self.np_random, _ = seeding.np_random()
        self._space: pymunk.Space | None = None
        self._window: Window | None = None

    @classmethod
    def from_config(cls, config: GameConfig, *, render_mode: str | None = None) -> raw_env:
        """The env of `config`'s game (every field given by name, so that it pickles as one)."""
        game = {f.name: getattr(config, f.name) for f in fields(GameConfig)}
        return cls(**game, render_mode=render_mode)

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
            pursuer_start, evader_start = draw_start(
                self.np_random, self._config, self._sees, *given
            )
        except ValueError:  # no random start found: the env stays as it was, generator included
            self.np_random = generator
            generator.bit_generator.state = saved
            raise

        self._space = build_space(self._config)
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
        frame = self.frame()
        if frame is None:
            raise ValueError("call reset() before render()")
        if self.render_mode == "rgb_array":
            return draw(frame, _arena_view(self._config))
        if self._window is None:
            self._window = Window(self.metadata["render_fps"])
        self._window.show(frame)
        return None

    def frame(self) -> Frame | None:
        """What a render shows now (`corner_env.render`); None before the first reset."""
        if self._space is None:
            return None
        return Frame(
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
            self._space = build_space(self._config)

    def close(self) -> None:
        """Close the render window, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None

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
                f"({unseen_because(pursuer, evader, self._config.sensing_range)})"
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

    def _sees(self, pursuer: tuple[float, float], evader: tuple[float, float]) -> bool:
        return in_range(*pursuer, *evader, self._config.sensing_range) and sees(
            self._sight_blocker, pursuer, evader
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
