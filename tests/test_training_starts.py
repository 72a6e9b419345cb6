"""Winnable starts (`policies.starts`) as the training scripts draw them: the rule's margin is
validated, and a view drawing them keeps a start given for one agent only."""

from __future__ import annotations

import numpy as np
import pytest

from corner_env import GameConfig, SingleAgentEnv
from policies.starts import WinnableRule, WinnableStarts
from training.players.registry import make_player

CONFIG = GameConfig(corner_angle=1.2)  # a corner whose bisector is no axis of the arena's box


def test_winnable_starts_keep_a_start_given_for_one_agent_only() -> None:
    opponent = make_player("corner_rush", "evader", CONFIG)
    env = SingleAgentEnv("pursuer", opponent, config=CONFIG, starts=WinnableStarts("evader"))
    p = (-3.0, 2.5)
    for seed in range(3):
        _, info = env.reset(seed=seed, options={"pursuer": p})
        np.testing.assert_allclose(info["pursuer_position"], p)


@pytest.mark.parametrize("bad", [-1, True, 1.5, "2", None])
def test_a_margin_that_is_no_whole_number_of_steps_is_refused(bad) -> None:
    with pytest.raises(ValueError, match=r"winnable_margin must be a whole number of steps >= 0"):
        WinnableRule(margin_steps=bad)
    assert WinnableRule(margin_steps=0).margin_steps == 0
