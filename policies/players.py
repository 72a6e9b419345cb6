"""Players that act from their observation alone: the dominant pursuer and scripted evaders.

Every player is built with the `GameConfig` of the game it plays, has `act(observation) -> action`
(a velocity as a fraction of top speed) and `reset()`, and is callable. None reaches into the env.

The dominant pursuer, the plan-aware evader and the shadow-seeking evader play the game the
analysis solves (`policies.value.SOLVED`: unlimited sensing) and refuse a config of another kind
with a ValueError naming them (`policies.value.check_solved`); `RandomEvader` and `StraightEvader`
play any game.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from corner_env import CONTACT_GAP, CornerRushEvader, GameConfig, decode_observation
from corner_env.geometry import (
    in_obstacle,
    polar_angle,
    reflect_across_bisector,
    unit_vector,
    velocity_toward,
)
from policies.paths import PursuitPlan
from policies.planner import plan_pursuit
from policies.value import check_solved

# Length units past the shadow's boundary ray that the shadow-seeking evader aims, so that it
# crosses the ray instead of stopping on it.
SHADOW_OVERSHOOT = 0.2


def out_of_obstacle(point: ArrayLike, corner_angle: float) -> np.ndarray:
    """`point`, or where it lies in the closed obstacle, the nearest point CONTACT_GAP outside it.

    The env keeps every agent at least CONTACT_GAP from the obstacle, but an observation stores
    positions in float32 (about 6e-7 length units at the arena's edge for the default width), so a
    position decoded from it can fall just inside an edge that is not an axis. The planner refuses
    positions in the obstacle; the true position is within the observation's resolution of the
    edge, so the player plans from the edge's free side.
    """
    point = np.asarray(point, dtype=float)
    if not in_obstacle(point[0], point[1], corner_angle):
        return point
    best: tuple[float, np.ndarray] = (math.inf, point)
    # Edges E1 and E2: each one's polar angle and that of the normal to its free side.
    edges = ((math.pi, math.pi / 2), (math.pi + corner_angle, corner_angle - math.pi / 2))
    for edge, normal in edges:
        u = np.array([math.cos(edge), math.sin(edge)])
        foot = max(0.0, float(point @ u)) * u
        distance = float(np.hypot(*(point - foot)))
        if distance < best[0]:
            best = (distance, foot + CONTACT_GAP * np.array([math.cos(normal), math.sin(normal)]))
    return best[1]


class _Player:
    def __init__(self, config: GameConfig | None = None) -> None:
        self.config = config if config is not None else GameConfig()

    def reset(self) -> None:
        """Forget the last episode."""

    def __call__(self, observation: ArrayLike) -> np.ndarray:
        return self.act(observation)

    def act(self, observation: ArrayLike) -> np.ndarray:
        raise NotImplementedError


class DominantPursuer(_Player):
    """The paper's dominant strategy (`policies.plan_pursuit`), in open-loop or feedback form.

    Open loop (`feedback=False`, as in the paper): the plan is made once, from the episode's start
    positions (in every observation), and followed: each step commands the velocity that puts the
    pursuer where the plan is one step later. Against every evader it keeps the evader's reachable
    set, hence the evader, in view until the plan's t_f*.

    Feedback (`feedback=True`): re-plans every step from the current positions and follows the new
    plan's first step. Its guarantee can only grow: at time t the evader is somewhere in R(t), and
    its reachable set from there, for the remaining time s, lies inside R(t + s); so the rest of the
    previous plan keeps the new reachable set in view at least as long as before, and the new plan
    (optimal for the new start) does at least as well: t + t_f*(p(t), e(t)) >= t_f*(p0, e0).
    When the evader does not play its worst case, the re-planned guarantee is strictly larger.
    """

    def __init__(self, config: GameConfig | None = None, *, feedback: bool = False) -> None:
        super().__init__(config)
        check_solved(self.config, type(self).__name__)
        self.feedback = bool(feedback)
        self._plan: PursuitPlan | None = None
        self._planned_from: tuple[float, ...] | None = None

    def reset(self) -> None:
        self._plan = None
        self._planned_from = None

    def plan_for(self, pursuer: ArrayLike, evader: ArrayLike) -> PursuitPlan:
        """The plan from these world positions with this player's game parameters (positions
        decoded just inside the obstacle are moved out of it first: `out_of_obstacle`)."""
        c = self.config
        pursuer = out_of_obstacle(pursuer, c.corner_angle)
        evader = out_of_obstacle(evader, c.corner_angle)
        return plan_pursuit(
            (float(pursuer[0]), float(pursuer[1])),
            (float(evader[0]), float(evader[1])),
            corner_angle=c.corner_angle,
            pursuer_speed=c.pursuer_speed,
            evader_speed=c.evader_speed,
        )

    def act(self, observation: ArrayLike) -> np.ndarray:
        seen = decode_observation(observation, self.config)
        reach = self.config.pursuer_speed * self.config.dt
        if self.feedback:
            plan = self.plan_for(seen.pursuer, seen.evader)
            self._plan = plan
            return velocity_toward(seen.pursuer, plan.position(self.config.dt), reach)
        key = (*seen.pursuer_start, *seen.evader_start)
        if self._plan is None or key != self._planned_from:
            self._plan = self.plan_for(seen.pursuer_start, seen.evader_start)
            self._planned_from = key
        return velocity_toward(seen.pursuer, self._plan.position(seen.time + self.config.dt), reach)

    @property
    def plan(self) -> PursuitPlan | None:
        """The plan followed at the last step (None before the first)."""
        return self._plan


class RandomEvader(_Player):
    """A fresh uniformly random direction at full speed every step, from its own generator."""

    def __init__(self, config: GameConfig | None = None, *, seed: int | None = None) -> None:
        super().__init__(config)
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self._rng = np.random.default_rng(self._seed)

    def act(self, observation: ArrayLike) -> np.ndarray:
        angle = self._rng.uniform(-math.pi, math.pi)
        return np.array((math.cos(angle), math.sin(angle)), dtype=np.float32)


class StraightEvader(_Player):
    """Runs at full speed in one fixed world direction (radians), sliding along walls."""

    def __init__(self, config: GameConfig | None = None, *, direction: float = 0.0) -> None:
        super().__init__(config)
        self.direction = float(direction)

    def act(self, observation: ArrayLike) -> np.ndarray:
        return np.array((math.cos(self.direction), math.sin(self.direction)), dtype=np.float32)


def _canonical(alpha: float, pursuer: np.ndarray) -> bool:
    """Whether the pursuer is in the upper component, so the game is solved mirrored."""
    return float(polar_angle(pursuer[0], pursuer[1], alpha)) > alpha


def _shadow_target(alpha: float, pursuer: np.ndarray, evader: np.ndarray) -> np.ndarray:
    """Nearest point (geodesically) of the pursuer's shadow to the evader.

    For a pursuer in the lower component the shadow is bounded by the ray from the corner pointing
    away from it (docs/planner.md, "The game in one bar"); the nearest point is the foot of the
    perpendicular on that ray, or the corner when the ray is more than a right angle away.
    Mirrored for the upper component.
    """
    mirrored = _canonical(alpha, pursuer)
    p = reflect_across_bisector(pursuer, alpha) if mirrored else pursuer
    e = reflect_across_bisector(evader, alpha) if mirrored else evader
    ray = float(polar_angle(p[0], p[1], alpha)) + math.pi
    delta = ray - float(polar_angle(e[0], e[1], alpha))
    if delta >= 0.5 * math.pi:
        target = np.zeros(2)
    else:
        along = math.hypot(e[0], e[1]) * math.cos(delta)
        target = along * np.array((math.cos(ray), math.sin(ray))) + SHADOW_OVERSHOOT * np.array(
            (math.cos(ray + 0.5 * math.pi), math.sin(ray + 0.5 * math.pi))
        )
    return reflect_across_bisector(target, alpha) if mirrored else target


class ShadowSeekingEvader(_Player):
    """Heads, at full speed, for the nearest point of the pursuer's current shadow (greedy).

    The shadow is what the obstacle hides: all the pursuer cannot see only where sight has no
    range, so this evader refuses a finite sensing range (`policies.value.check_solved`)."""

    def __init__(self, config: GameConfig | None = None) -> None:
        super().__init__(config)
        check_solved(self.config, type(self).__name__)

    def act(self, observation: ArrayLike) -> np.ndarray:
        seen = decode_observation(observation, self.config)
        target = _shadow_target(self.config.corner_angle, seen.pursuer, seen.evader)
        return unit_vector(target - seen.evader)


class PlanAwareEvader(_Player):
    """The worst case for the open-loop dominant pursuer: it knows the plan and attacks its end.

    It plans the pursuer's open-loop path from the start positions, then runs straight at full speed
    to where the final bar l_{t_f*} touches its reachable disc (the foot of the perpendicular from
    its start on that bar), arriving at t_f*, and keeps going across. When the plan ends at the
    corner escape it runs to the corner instead and then along the hidden edge. Against the
    open-loop pursuer it should break sight right after t_f*; against a pursuer that wins, nothing
    can.
    """

    def __init__(self, config: GameConfig | None = None) -> None:
        super().__init__(config)
        check_solved(self.config, type(self).__name__)
        self._corner = CornerRushEvader(self.config)
        self._target: np.ndarray | None = None
        self._key: tuple[float, ...] | None = None

    def reset(self) -> None:
        self._target = None
        self._key = None

    def attack_point(self, pursuer0: np.ndarray, evader0: np.ndarray) -> np.ndarray:
        """Where this evader runs: the final bar's touching point of its disc, or the corner."""
        c = self.config
        plan = DominantPursuer(c).plan_for(pursuer0, evader0)
        alpha = c.corner_angle
        mirrored = _canonical(alpha, pursuer0)
        e = reflect_across_bisector(evader0, alpha) if mirrored else evader0
        r_e = float(np.hypot(e[0], e[1]))
        if plan.terminal != "bar" or r_e == 0.0:
            return np.zeros(2)  # the corner: the only attack left
        spread = math.asin(min(1.0, c.evader_speed * plan.tracking_time / r_e))
        angle = float(polar_angle(e[0], e[1], alpha)) + spread
        foot = r_e * math.cos(spread) * np.array((math.cos(angle), math.sin(angle)))
        return reflect_across_bisector(foot, alpha) if mirrored else foot

    def act(self, observation: ArrayLike) -> np.ndarray:
        seen = decode_observation(observation, self.config)
        key = (*seen.pursuer_start, *seen.evader_start)
        if self._target is None or key != self._key:
            self._target = self.attack_point(seen.pursuer_start, seen.evader_start)
            self._key = key
        if not self._target.any():  # the corner: run in, then along the edge the pursuer cannot see
            return self._corner.act(observation)
        return unit_vector(self._target - seen.evader_start)
