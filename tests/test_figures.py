"""The figures: fixed colours, what the maps and renders draw, and the command behind docs/."""

from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.quiver import Quiver

from corner_env import GameConfig, colours, parallel_env
from corner_env import play as play_command
from corner_env import render as module
from corner_env.geometry import in_obstacle, in_star_region
from corner_env.render import render_frame, zoom_view
from policies.partition import compute_partition, draw_strategy_map, draw_winner_map
from training import figures
from training.evaluation import plots
from training.evaluation.evaluate import EpisodeResult, draw_starts, evaluate

ROOT = Path(__file__).resolve().parents[1]
STILL = {"pursuer": [0.0, 0.0], "evader": [0.0, 0.0]}


def _rgba(colour: colours.RGB) -> np.ndarray:
    return np.array([*colours.unit_rgb(colour), 1.0])


# --- maps of starts ----------------------------------------------------------------------------


def test_a_word_has_one_colour_whichever_words_a_map_shows() -> None:
    # Two evader starts whose maps show different sets of words: a colour map resampled to the
    # words present would give a word shared by both two different colours.
    parts = [
        compute_partition((-1.0, 1.732), extent=6.0, size=8, word_size=14),
        compute_partition((-4.0, 3.0), evader_speed=0.3, extent=6.0, size=8, word_size=14),
    ]
    shown = []
    for part in parts:
        fig, ax = plt.subplots()
        shown.append(draw_strategy_map(ax, part))
        fig.canvas.draw()
        faces = ax.collections[0].get_facecolors()
        words = part.words.ravel()
        for key in set(words) - {""}:
            assert np.allclose(faces[words == key], _rgba(colours.word_colour(key)), atol=1e-3)
        plt.close(fig)
    assert set(shown[0]) != set(shown[1]) and set(shown[0]) & set(shown[1])


def test_every_plan_the_planner_writes_has_a_distinct_colour() -> None:
    assert len(set(colours.WORD_COLOURS.values())) == len(colours.WORD_COLOURS)
    part = compute_partition((-1.0, 1.732), evader_speed=1.2, extent=6.0, size=4, word_size=20)
    for key in set(part.words.ravel()) - {""}:
        colours.word_colour(key)  # raises for a key without a colour
    with pytest.raises(ValueError, match="key must be one of"):
        colours.word_colour("ST-ST/bar")


def test_heading_arrows_only_where_the_pursuer_moves() -> None:
    part = compute_partition((-1.0, 1.732), extent=6.0, size=4, word_size=24)
    fig, ax = plt.subplots()
    draw_strategy_map(ax, part)
    (quiver,) = [c for c in ax.collections if isinstance(c, Quiver)]
    x, y = np.asarray(quiver.X), np.asarray(quiver.Y)
    plt.close(fig)
    assert x.size > 100
    assert not in_obstacle(x, y, math.pi / 2).any()
    assert not in_star_region(x, y, math.pi / 2).any()
    assert np.all(np.hypot(quiver.U, quiver.V) > 0.5)  # unit headings, no zero-length arrows
    # Where the evader starts hidden, nothing moves either (t_f* = 0 there).
    keys = part.words[
        np.abs(part.word_xs[:, None] - y[None, :]).argmin(axis=0),
        np.abs(part.word_xs[:, None] - x[None, :]).argmin(axis=0),
    ]
    assert (part.words == "hidden").sum() > 10
    assert not np.isin(keys, ["hidden", "S*/star", ""]).any()


def test_long_escapes_are_not_drawn_white_like_empty_space() -> None:
    part = compute_partition((-1.0, 1.732), extent=8.0, size=60, word_size=0)
    fig, ax = plt.subplots()
    mesh = draw_winner_map(ax, part)
    longest = float(np.nanmax(np.where(np.isfinite(part.tracking_time), part.tracking_time, 0)))
    late = np.array(mesh.cmap(mesh.norm(longest))[:3])
    soon = np.array(mesh.cmap(mesh.norm(0.0))[:3])
    plt.close(fig)
    assert longest > 3.0  # the map has late escapes: R_e / v_e = 3.33 s
    for other in ((1.0, 1.0, 1.0), colours.unit_rgb(colours.BACKGROUND)):
        assert np.abs(late - other).max() > 0.25
    assert late.sum() > soon.sum() + 1.0  # late escapes light, quick ones dark


# --- renders ------------------------------------------------------------------------------------


def _drawn(frame: np.ndarray, colour: colours.RGB) -> np.ndarray:
    """Where `frame` has `colour`, but for the legend's sample lines (top left)."""
    mask = np.all(frame == colour, axis=-1)
    mask[: module.LEGEND_HEIGHT, :40] = False
    return mask


def _bar_pixels(frame: np.ndarray) -> int:
    return int(_drawn(frame, colours.BAR).sum())


def test_bar_is_drawn_until_the_reachable_disc_covers_the_corner() -> None:
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": (4.0, -1.0), "evader": (-2.0, 1.0)})
    deadline = math.hypot(-2.0, 1.0) / game.config.evader_speed  # 3.73 s: the disc reaches O
    steps = math.floor(deadline / game.config.dt)
    for _ in range(steps):
        game.step(STILL)
    assert _bar_pixels(game.render()) > 100
    assert _legend_pixels(game.render(), colours.BAR) > 0
    game.step(STILL)
    assert game.agents  # still in sight: only the bar's meaning ended
    assert _bar_pixels(game.render()) == 0
    assert _legend_pixels(game.render(), colours.BAR) == 0  # the legend lists what is drawn


def _legend_pixels(frame: np.ndarray, colour: colours.RGB) -> int:
    """Pixels of `colour` in the legend's sample lines (top left)."""
    return int(np.all(frame[: module.LEGEND_HEIGHT, :40] == colour, axis=-1).sum())


def _scale_bar_pixels(frame: np.ndarray) -> int:
    row = frame[module.WINDOW_SIZE - 16]
    return int(np.all(row == colours.TEXT, axis=-1).sum())


def test_zoomed_render_frames_the_agents_with_a_round_scale_bar() -> None:
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": (1.5, -1.5), "evader": (-1.0, 1.0)})
    for _ in range(10):
        game.step({"pursuer": [0.0, 1.0], "evader": [1.0, 0.0]})
    view = zoom_view(game)
    arena = render_frame(game)
    zoomed = render_frame(game, view)
    assert np.array_equal(arena, game.render())  # the default is what render() draws
    assert view.pixels_per_unit > 2 * module.WINDOW_SIZE / (2 * game.config.arena_half_width)
    # The pursuer's dot, found by its colour, sits where the view puts the pursuer.
    rows, cols = np.nonzero(_drawn(zoomed, colours.PURSUER))
    p = game.state()[0:2] * game.config.arena_half_width
    expected = ((p[0] - view.left) * view.pixels_per_unit, (view.top - p[1]) * view.pixels_per_unit)
    assert abs(cols.mean() - expected[0]) < 2 and abs(rows.mean() - expected[1]) < 2
    assert rows.min() > module.LEGEND_HEIGHT  # below the legend
    # The whole arena: 32 pixels a unit; 120 pixels is 3.75 units, the nearest round length is 5.
    assert abs(_scale_bar_pixels(arena) - 5 * 32) <= 3
    length = _scale_bar_pixels(zoomed) / view.pixels_per_unit
    assert any(abs(length - m * 10.0**k) < 0.03 * length for m in (1, 2, 5) for k in (-1, 0, 1))


def test_zoom_never_shows_the_arena_smaller_than_render() -> None:
    game = parallel_env(render_mode="rgb_array")
    game.reset(options={"pursuer": (9.0, -9.0), "evader": (-9.0, 9.0)})
    assert zoom_view(game) == module._arena_view(game.config)


def test_render_frame_rejects_bad_input() -> None:
    game = parallel_env(render_mode="rgb_array")
    with pytest.raises(ValueError, match="reset"):
        render_frame(game)
    game.reset(seed=0)
    with pytest.raises(TypeError, match="view must be None or a RenderView"):
        render_frame(game, (0.0, 0.0, 1.0))
    with pytest.raises(TypeError, match="game must be"):
        zoom_view(object())
    plain = parallel_env()
    plain.reset(seed=0)
    with pytest.raises(ValueError, match="render_mode"):
        render_frame(plain)
    with pytest.raises(ValueError, match="render_mode"):
        zoom_view(plain)


def test_play_gif_has_a_frame_per_step_and_zooms_by_default(tmp_path: Path) -> None:
    result = play_command.play(tmp_path, seed=0, random_start=False, gif=True)
    steps = round(result["tracking_time"] / GameConfig().dt)
    with Image.open(tmp_path / "corner_tracking.gif") as gif:
        assert gif.n_frames == steps + 1
        assert gif.info["duration"] == 50  # ms: one step of dt, real time
    zoomed = np.asarray(Image.open(tmp_path / "corner_tracking.png").convert("RGB"))
    play_command.play(tmp_path / "arena", seed=0, random_start=False, gif=False, zoom=False)
    arena = np.asarray(Image.open(tmp_path / "arena" / "corner_tracking.png").convert("RGB"))
    # The same episode; zoomed in, the agents' trails take more pixels.
    trail = lambda f: np.all(f == colours.PURSUER_TRAIL, axis=-1).sum()  # noqa: E731
    assert trail(zoomed) > 1.5 * trail(arena)


# --- learned players' figures -------------------------------------------------------------------


def test_ratio_axis_reads_round_ratios_near_one() -> None:
    fig, ax = plt.subplots()
    ax.set_yscale("log")
    ax.set_ylim(0.95, 40.0)
    ticks = plots.ratio_ticks(ax)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels()]
    plt.close(fig)
    assert {1, 1.5, 2, 5, 10, 20} <= set(ticks)
    assert "1.5" in labels and "10" in labels and not any("^" in label for label in labels)


@pytest.mark.parametrize("n", range(1, 13))
def test_trajectory_panels_leave_at_most_the_legend_cell_empty(n: int) -> None:
    rows, cols = plots.panel_grid(n)
    assert rows * cols - n in (0, 1) and rows <= cols <= plots.MAX_PANELS_PER_ROW


def test_trajectory_figure_panels_share_extent_and_colour_bar() -> None:
    config = GameConfig()
    starts = draw_starts(config, 3, 0, None)
    report = evaluate("analytic", ["plan_aware"], config, starts, record=True)
    episodes = report["episodes"]["plan_aware"]
    quick = EpisodeResult(**{**vars(episodes[0]), "tf_star": 0.03})
    stuck = EpisodeResult(**{**vars(episodes[0]), "ratio": 9.95})  # never got out of sight
    shown = plots.representative([quick, stuck, *episodes], 3)
    assert shown[0] in episodes and quick not in shown  # the typical episode first
    assert stuck is shown[1]  # then the others in their order
    fig = plots.trajectory_figure(shown, config, "title")
    panels = [ax for ax in fig.axes if ax.get_title()]
    colour_bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(panels) == 3 and len(colour_bars) == 1
    assert len({(ax.get_xlim(), ax.get_ylim()) for ax in panels}) == 1
    legend = fig.legends[0] if fig.legends else next(ax.get_legend() for ax in fig.axes)
    assert "sight broke" in [t.get_text() for t in legend.get_texts()]
    plt.close(fig)


# --- the command behind docs/ -------------------------------------------------------------------


def test_the_docs_show_exactly_the_figures_the_command_writes() -> None:
    pages = "".join(p.read_text() for p in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
    assert set(re.findall(r"\]\((?:docs/)?([\w.-]+\.png)\)", pages)) == set(figures.FIGURES)
    assert {p.name for p in (ROOT / "docs").glob("*.png")} == set(figures.FIGURES)
    for name in figures.FIGURES:
        assert (ROOT / "docs" / name).stat().st_size < 200_000


def test_figures_command_writes_every_docs_figure(tmp_path: Path) -> None:
    written = figures.main(["--small", "--out", str(tmp_path), "--runs-dir", str(tmp_path / "r")])
    assert sorted(p.name for p in written) == sorted(figures.FIGURES)
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size < 200_000


def _eval_csv(path: Path, rows: int) -> Path:
    """An eval.csv of `rows` evaluations on 20 starts, the min ratio at the optimum, 1."""
    lines = ["timesteps,mean_ratio,median_ratio,min_ratio,max_ratio,escape_rate,rated,wall_s"]
    lines += [
        f"{1000 * (k + 1)},{3.0 - 0.2 * k},{2.5 - 0.2 * k},1.0,8.0,0.5,20,1" for k in range(rows)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_learning_curve_legend_names_every_line_and_the_band(tmp_path: Path) -> None:
    fig = plots.curve_figure([_eval_csv(tmp_path / "eval.csv", rows=9)], ["PPO evader"])
    ratio_axes = fig.axes[0]
    texts = [t.get_text() for t in ratio_axes.get_legend().get_texts()]
    assert texts == [
        "optimum, 1",
        "PPO evader: mean (9 evaluations of 20 rated starts each)",
        "PPO evader: min to max",
        "PPO evader: min",
        "PPO evader: median",
    ]
    lines = {line.get_label(): line for line in ratio_axes.get_lines()}
    # The min line runs at 1 here: it must be drawn over the optimum's line, not under it.
    assert lines["PPO evader: min"].get_zorder() > lines["optimum, 1"].get_zorder()
    assert ratio_axes.get_ylim()[0] < 0.95  # and not along the frame
    plt.close(fig)


def test_trajectory_figure_explains_its_background_in_readable_text() -> None:
    config = GameConfig(max_cycles=100)
    starts = draw_starts(config, 2, 0, None)
    report = evaluate("analytic", ["plan_aware"], config, starts, record=True)
    fig = plots.trajectory_figure(report["episodes"]["plan_aware"], config, "title")
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    texts = {t.get_text() for legend in legends for t in legend.get_texts()}
    background = {"pursuer wins from there", "evader wins (t_f*: colour bar)", "star region S*"}
    assert background | {"obstacle"} <= texts
    fig.canvas.draw()
    shown = [t for t in fig.findobj(matplotlib.text.Text) if t.get_text() and t.get_visible()]
    assert min(t.get_fontsize() for t in shown) >= 10
    plt.close(fig)


# --- the zoomed render: what it frames, its scale bar ------------------------------------------

# (pursuer start, evader start, pursuer command, evader command): episodes off to one side of the
# corner, so that a view centred anywhere but on them would cut them off.
ZOOM_EPISODES = [
    ((1.5, -1.5), (-1.0, 1.0), (0.0, 1.0), (1.0, 0.0)),
    ((4.0, -3.0), (-2.5, 3.5), (0.3, 1.0), (-1.0, 0.2)),
    ((-3.0, 2.5), (2.0, -0.5), (1.0, 0.3), (0.0, -1.0)),
]


@pytest.mark.parametrize(("pursuer", "evader", "push", "run"), ZOOM_EPISODES)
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
    of them to the pixel (the 3 % that the arena-wide scale bar's check allows would let a length
    of 10.3 ** k pass for 10 ** k)."""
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
