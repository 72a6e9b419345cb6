"""Training's players and wrappers where mutation testing (tools/mutation.py) found no test: a live
model played as its training wrappers saw it, starts given in part, a pool of seeded opponents,
the margin's validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from stable_baselines3 import PPO

from corner_env import GameConfig, SingleAgentEnv
from corner_env.geometry import reflect_across_bisector
from policies.starts import WinnableRule
from training.layers.starts import WinnableStarts
from training.layers.wrappers import CanonicalFrame
from training.players.model_players import PolicyPlayer
from training.players.registry import OpponentPool, make_player

ALPHA = 1.2  # a corner whose bisector is no axis of the arena's box
CONFIG = GameConfig(corner_angle=ALPHA)
UPPER = ((-3.0, 2.5), (2.0, 3.0))  # a pursuer in the upper component, the evader in its sight


def mirror(point: tuple[float, float]) -> tuple[float, float]:
    x, y = reflect_across_bisector(point, ALPHA)
    return float(x), float(y)


def pursuer_env() -> SingleAgentEnv:
    return SingleAgentEnv("pursuer", make_player("corner_rush", "evader", CONFIG), config=CONFIG)


def test_a_canonical_heading_model_plays_mirror_starts_as_mirror_images() -> None:
    # An untrained (random-weight) policy: what is tested is how the player wraps any policy.
    model = PPO("MlpPolicy", CanonicalFrame(pursuer_env()), n_steps=64, seed=0, device="cpu")
    model.corner_tracking = {"canonical_frame": True, "heading_actions": True}
    player = PolicyPlayer(model, corner_angle=ALPHA)
    (p, e), env = UPPER, pursuer_env()
    upper, _ = env.reset(options={"pursuer": p, "evader": e})
    lower, _ = env.reset(options={"pursuer": mirror(p), "evader": mirror(e)})
    a_upper, a_lower = player.act(upper), player.act(lower)
    # Heading actions: full speed (an untrained Gaussian's mean is far from unit length).
    assert abs(math.hypot(*a_upper) - 1.0) < 1e-6
    raw = model.predict(lower, deterministic=True)[0]
    assert abs(math.hypot(*raw) - 1.0) > 0.05
    # The mirrored start is played as the mirror image of the same game.
    np.testing.assert_allclose(a_upper, mirror(tuple(a_lower)), atol=1e-5)
    # Deterministic: the policy's mean action, the same at every call.
    np.testing.assert_array_equal(player.act(upper), a_upper)


def test_winnable_starts_keep_a_start_given_for_one_agent_only() -> None:
    env = WinnableStarts(pursuer_env())
    p = (-3.0, 2.5)
    for seed in range(3):
        _, info = env.reset(seed=seed, options={"pursuer": p})
        np.testing.assert_allclose(info["pursuer_position"], p)


def test_a_pool_of_random_evaders_seeds_each_its_own_way() -> None:
    pool = OpponentPool(["random", "random", "random"], "evader", CONFIG, seed=0)
    observation, _ = pursuer_env().reset(seed=0)
    first = [tuple(player.act(observation)) for player in pool.players]
    assert len(set(first)) == 3  # three generators, no two alike


@pytest.mark.parametrize("bad", [-1, True, 1.5, "2", None])
def test_a_margin_that_is_no_whole_number_of_steps_is_refused(bad) -> None:
    with pytest.raises(ValueError, match=r"winnable_margin must be a whole number of steps >= 0"):
        WinnableRule(margin_steps=bad)
    assert WinnableRule(margin_steps=0).margin_steps == 0
