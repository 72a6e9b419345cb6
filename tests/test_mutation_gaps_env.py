"""Env behaviour that mutation testing (tools/mutation.py) found no test for."""

from __future__ import annotations

import pytest

from corner_env import corner_tracking as module
from corner_env import parallel_env
from corner_env.corner_tracking import zoom_view

# (pursuer start, evader start, pursuer command, evader command): episodes off to one side of the
# corner, so that a view centred anywhere but on them would cut them off.
EPISODES = [
    ((1.5, -1.5), (-1.0, 1.0), (0.0, 1.0), (1.0, 0.0)),
    ((4.0, -3.0), (-2.5, 3.5), (0.3, 1.0), (-1.0, 0.2)),
    ((-3.0, 2.5), (2.0, -0.5), (1.0, 0.3), (0.0, -1.0)),
]


@pytest.mark.parametrize(("pursuer", "evader", "push", "run"), EPISODES)
def test_the_zoomed_view_frames_the_corner_the_start_and_both_trails(
    pursuer, evader, push, run
) -> None:
    """Every place the zoomed view is meant to frame (the corner, the evader's start, each
    agent's position at every step so far) lies in the window, below the legend, with
    ZOOM_MARGIN to spare where the arena leaves room (positions read from the env's state)."""
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": pursuer, "evader": evader})
    half = game.config.arena_half_width
    places = [(0.0, 0.0), evader, *(game.state()[0:4] * half).reshape(2, 2)]
    for _ in range(12):
        game.step({"pursuer": list(push), "evader": list(run)})
        places.extend((game.state()[0:4] * half).reshape(2, 2))
    view = zoom_view(game)
    assert view != module._arena_view(game.config)  # zoomed in, not the whole arena
    width = module.WINDOW_SIZE / view.pixels_per_unit
    below_legend = (module.WINDOW_SIZE - module.LEGEND_HEIGHT) / view.pixels_per_unit
    spare = 0.999 * module.ZOOM_MARGIN
    for x, y in places:
        assert view.left + spare <= x <= view.left + width - spare or abs(x) + spare > half
        top = view.top - module.LEGEND_HEIGHT / view.pixels_per_unit
        assert top - below_legend + spare <= y <= top - spare or abs(y) + spare > half
