"""The arithmetic of the training layers, which needs no stable-baselines3 (the layers themselves,
`VecHeadingActions`, `VecCanonicalFrame`, `VecValueShaping`, are VecEnv wrappers in
`training.layers.vec_envs`): `as_heading`, `to_canonical`, `heading_space`, `value_potentials`;
and the single-env wrappers a saved model's spaces are rebuilt from (`training.sb3.model_files`):
`HeadingActions`, `CanonicalFrame`."""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig
from corner_env.geometry import polar_angle, reflect_across_bisector
from policies.value import game_values


def as_heading(action: ArrayLike) -> np.ndarray:
    """`action` scaled to unit length (zero stays zero): full speed in the commanded direction.
    One action (2,), or a stack (N, 2) of them, one per row (float32 either way)."""
    a = np.asarray(action, dtype=np.float32)
    length = np.hypot(a[..., 0], a[..., 1])
    moving = length > 0.0
    return np.where(moving[..., None], a / np.where(moving, length, 1.0)[..., None], a)


def to_canonical(
    observation: ArrayLike, corner_angle: float
) -> tuple[np.ndarray, bool | np.ndarray]:
    """The observation in the canonical frame, and whether it had to be reflected for that.

    The planner's reduction (`policies.planner`, step 1): a game whose pursuer is in the upper
    component of free space (polar angle > corner_angle) is the mirror image, across S*'s
    bisector, of one whose pursuer is in the lower component. Its four positions are reflected;
    the time and the line of sight stay. Reflect the action chosen there back with
    `reflect_across_bisector` (a reflection is its own inverse).

    One observation (10,) gives a bool; a stack (N, 10), one game per row, gives the rows in the
    canonical frame and an (N,) mask of the reflected ones (the same test and arithmetic).
    """
    obs = np.asarray(observation, dtype=np.float32)
    rows = obs.reshape(-1, obs.shape[-1])
    upper = ~(polar_angle(rows[:, 0], rows[:, 1], corner_angle) <= corner_angle)
    if upper.any():
        rows = rows.copy()
        positions = rows[upper, :8].reshape(-1, 4, 2)
        rows[upper, :8] = reflect_across_bisector(positions, corner_angle).reshape(-1, 8)
        obs = rows.reshape(obs.shape)
    return obs, (bool(upper[0]) if obs.ndim == 1 else upper)


def heading_space(bound: float = 1.0) -> gymnasium.spaces.Box:
    """The action space a heading learner acts in: [-bound, bound]^2 (the env's box is bound 1).

    Why wider than the env's box: SB3 clips a PPO policy's action to its action space before the
    env sees it, component by component, and a mean outside the box then loses its direction:
    every heading whose components both exceed the bound becomes a diagonal. Measured: the
    shipped `models/pursuer_default.zip`, trained in the env's box, runs at exactly 45 degrees
    from its worst starts, its mean (1.66, 2.39) clipped to (1, 1), where the optimal heading is
    63 degrees. `as_heading` needs only a direction, so a wide box (`--heading-bound 1000`:
    finite, as SB3 requires, far beyond the policy's means) keeps every heading the network
    means. It is not the pursuer's default, by measurement (README): a PPO pursuer trained in it
    did worse on the bar starts (worst 0.145 against 0.823 after 3 M steps), though both policies'
    means and noise are of the same size (|mean| about 3, standard deviation about 0.43); in the
    box the pursuer plays a clipped diagonal from 61 % of the suite's starts, near enough to the
    optimal heading on most of them. SAC squashes its actions by tanh and scales them to the
    bounds, so its headings are the same in any box.
    """
    return gymnasium.spaces.Box(-bound, bound, (2,), np.float32)


class HeadingActions(gymnasium.ActionWrapper):
    """The learner picks a heading; the agent always moves at top speed (`as_heading`). The
    learner acts in `heading_space(bound)` (which says why the training scripts widen it).

    The evader's optimal play is always at top speed (it runs straight to the final bar or to the
    corner), so this removes speeds below the top one from what it must learn to avoid.
    """

    def __init__(self, env: gymnasium.Env, bound: float = 1.0) -> None:
        super().__init__(env)
        self.action_space = heading_space(bound)

    def action(self, action: ArrayLike) -> np.ndarray:
        return as_heading(action)


class CanonicalFrame(gymnasium.Wrapper):
    """The learner plays every game in the canonical frame (`to_canonical`): where the pursuer is
    in the upper component the learner sees the reflected game and its action is reflected back.

    One policy then covers both mirror-image halves of the starts, as the planner does, instead
    of learning each half on its own (a PPO pursuer without this failed mostly on upper starts).
    Reflected positions can leave the observation's box of half-width 1 (the box is not symmetric
    about a bisector other than pi/4's), so its position bounds widen to sqrt(2).
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.corner_angle = env.unwrapped.config.corner_angle
        low, high = env.observation_space.low.copy(), env.observation_space.high.copy()
        low[:8], high[:8] = -math.sqrt(2.0), math.sqrt(2.0)
        self.observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self._mirrored = False

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        observation, self._mirrored = to_canonical(observation, self.corner_angle)
        return observation, info

    def step(self, action: ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._mirrored:
            action = reflect_across_bisector(action, self.corner_angle).astype(np.float32)
        observation, reward, terminated, truncated, info = self.env.step(action)
        observation, self._mirrored = to_canonical(observation, self.corner_angle)
        return observation, reward, terminated, truncated, info


def value_potentials(
    pursuers: ArrayLike, evaders: ArrayLike, los: ArrayLike, times: ArrayLike, config: GameConfig
) -> np.ndarray:
    """The shaping potential V(s) of N game states at once (`training.layers.vec_envs.
    VecValueShaping`): min(t_f*, H - t) where the
    pursuer sees the evader, 0 where it does not; positions (N, 2), `los` and `times` (N,).
    One `game_values` call for the games in sight (t_f* bit for bit `plan_pursuit`'s)."""
    seen = np.asarray(los, dtype=bool)
    potentials = np.zeros(len(seen))
    if seen.any():
        c = config
        t = game_values(
            np.asarray(pursuers, dtype=float)[seen],
            np.asarray(evaders, dtype=float)[seen],
            corner_angle=c.corner_angle,
            pursuer_speed=c.pursuer_speed,
            evader_speed=c.evader_speed,
        ).tracking_time
        potentials[seen] = np.minimum(t, c.horizon - np.asarray(times, dtype=float)[seen])
    return potentials
