"""Env behaviour that mutation testing (tools/mutation.py) found no test for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env import GameConfig, colours, parallel_env
from corner_env import render as module
from corner_env.render import render_frame, zoom_view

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


def test_the_scale_bar_of_the_closest_zoom_is_a_round_length() -> None:
    """At the closest zoom (ZOOM_MIN_WIDTH framed: 160 pixels a unit) SCALE_BAR_PIXELS is 0.75
    units, between the round lengths 0.5 and 1 (1, 2 or 5 times a power of ten): the bar is one
    of them to the pixel (the figure test's 3 % tolerance let 10.3 ** k for 10 ** k through)."""
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": (0.3, -0.3), "evader": (-0.3, 0.3)})
    view = zoom_view(game)
    assert view.pixels_per_unit == pytest.approx(
        min(module.WINDOW_SIZE, module.WINDOW_SIZE - module.LEGEND_HEIGHT) / module.ZOOM_MIN_WIDTH
    )
    frame = render_frame(game, view)
    # The bar's line, drawn in the text colour along the row 16 pixels from the bottom.
    row = frame[module.WINDOW_SIZE - 16]
    pixels = int(np.all(row == colours.TEXT, axis=-1).sum())
    rounds = [m * 10.0**k * view.pixels_per_unit for m in (1, 2, 5) for k in (-2, -1, 0, 1)]
    assert min(abs(pixels - r) for r in rounds) <= 2, pixels


@pytest.mark.parametrize("corner", [(-1, 1), (1, 1), (-1, -1), (1, -1)])
def test_agents_driven_into_the_arenas_corners_stay_in_the_arena(corner) -> None:
    """The four walls close the arena at its corners: both agents, started half a unit and a
    unit from a corner (all four are free space at corner angle 0.3) and driven out along
    either wall or across the corner for three seconds (far enough for both), stay inside
    [-half, half]^2 and end against the walls they are driven into, up to the observation's
    float32 rounding. A wall box cut short by its thickness left a gap at the corner, beyond
    the arena, where a move is refused: the agents stuck a step short of the wall."""
    sx, sy = corner
    for push in ((sx, 0.0), (0.0, sy), (sx, sy)):
        game = parallel_env(corner_angle=0.3)
        half = game.config.arena_half_width
        near = (sx * (half - 0.5), sy * (half - 0.5))
        game.reset(options={"pursuer": near, "evader": (sx * (half - 1.0), sy * (half - 1.0))})
        for _ in range(60):
            game.step({"pursuer": list(push), "evader": list(push)})
            assert game.agents  # both see each other, close together in one corner
            assert np.all(np.abs(game.state()[0:4]) <= 1.0), (push, game.state()[0:4] * half)
        driven = np.array([push[0] != 0.0, push[1] != 0.0] * 2)
        gap = half * (1.0 - np.abs(game.state()[0:4].astype(float)))
        assert np.all(gap[driven] <= 1e-5 * half), (push, gap)


@pytest.mark.parametrize("corner_angle", [0.3, 0.6 * math.pi, 0.78 * math.pi])
def test_the_render_fills_the_obstacle_and_s_star_to_the_arenas_corners(corner_angle) -> None:
    """Pixels well inside the obstacle (polar angles in (pi, pi + corner_angle)) are drawn in its
    colour and pixels well inside S* (polar angles in (0, corner_angle)) in S*'s, out to the
    arena's corners: the clipped wedge keeps the arena corners it spans (a corner's angle taken
    wrong dropped one, and a triangle of the obstacle was drawn as free space)."""
    game = parallel_env(render_mode="rgb_array", corner_angle=corner_angle)
    half = game.config.arena_half_width
    # The agents and what is drawn about them (the reachable disc, the bar) near one spot.
    game.reset(options={"pursuer": (0.6, -0.4), "evader": (-0.5, 0.45)})
    frame = render_frame(game)
    view = module._arena_view(game.config)
    side = np.linspace(-0.97 * half, 0.97 * half, 60)
    x, y = (a.ravel() for a in np.meshgrid(side, side))
    far = np.hypot(x, y) > 3.0  # clear of the agents, the disc and the legend's corner
    angle = np.mod(np.arctan2(y, x), 2 * math.pi)
    rows = ((view.top - y) * view.pixels_per_unit).astype(int)
    cols = ((x - view.left) * view.pixels_per_unit).astype(int)
    legend = (rows < module.LEGEND_HEIGHT) | (rows > module.WINDOW_SIZE - 60)
    for inside, colour in (
        ((angle > math.pi + 0.05) & (angle < math.pi + corner_angle - 0.05), colours.OBSTACLE),
        ((angle > 0.05) & (angle < corner_angle - 0.05), colours.STAR),
    ):
        pick = inside & far & ~legend
        assert pick.sum() > 20
        drawn = np.all(frame[rows[pick], cols[pick]] == colour, axis=-1)
        assert drawn.mean() >= 0.98, (colour, drawn.mean())


def test_a_finite_sensing_range_is_drawn_around_the_pursuer() -> None:
    """A ring of the range's radius about the pursuer, and a legend row, only where the range is
    finite: the default game's frame has neither."""
    starts = {"pursuer": (2.0, -3.0), "evader": (3.0, -2.0)}
    frames = {}
    for sensing_range in (2.0, math.inf):
        game = parallel_env(render_mode="rgb_array", sensing_range=sensing_range)
        game.reset(options=starts)
        frames[sensing_range] = render_frame(game)
    view = module._arena_view(GameConfig())
    ring = colours.PURSUER_TRAIL

    def near(frame: np.ndarray, x: float, y: float) -> bool:
        col = int((x - view.left) * view.pixels_per_unit)
        row = int((view.top - y) * view.pixels_per_unit)
        patch = frame[row - 2 : row + 3, col - 2 : col + 3].reshape(-1, 3)
        return bool((patch == ring).all(axis=1).any())

    for angle in (0.5, 2.0, 4.0):  # points on the ring, away from the evader and its start
        x, y = 2.0 + 2.0 * math.cos(angle), -3.0 + 2.0 * math.sin(angle)
        assert near(frames[2.0], x, y), angle
        assert not near(frames[math.inf], x, y), angle
    legend_rows = module.LEGEND_HEIGHT
    assert (frames[2.0][:legend_rows] != frames[math.inf][:legend_rows]).any()
