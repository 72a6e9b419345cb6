"""Workspace partitions like the paper's Figs. 11, 13 and 14, as a PNG.

For one evader start: the winner-based map (who wins from each pursuer start, and t_f* where the
evader does) and the strategy-based map (the optimal word and how the game ends from each start)
with the pursuer's initial heading as arrows. Colours are fixed (`corner_env.colours`): the same
word / terminal has the same colour in every map, whichever words a map happens to show.

    python -m policies.partition --evader -1 1.732 --out reports/partition.png
"""

from __future__ import annotations

import argparse
import importlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from corner_env import colours
from corner_env.geometry import distance_to_obstacle, in_obstacle
from policies.planner import plan_pursuit
from policies.solver import check_parameters
from policies.value import tracking_time

if TYPE_CHECKING:  # matplotlib is the render extra's, imported only to draw
    from matplotlib.axes import Axes
    from matplotlib.collections import QuadMesh
    from matplotlib.colors import Colormap, Normalize

# What each terminal means, for the strategy map's legend.
TERMINAL_MEANING = {
    "star": "pursuer reaches S*",
    "bar": "the bar catches the pursuer",
    "corner": "evader reaches the corner",
}
SPECIAL_MEANING = {
    "S*/star": "S*/star: starts in S*",
    "bar": "bar: evader on the corner (t_f* = 0)",
    "hidden": "hidden: evader out of sight at the start (t_f* = 0)",
}
# Keys whose plans do not move: no heading arrow there.
MOTIONLESS = ("S*/star", "bar", "hidden")
# An evader start this close to the obstacle (relative to its distance from the corner) is on its
# edge: the closed obstacle's test alone lets one edge through, by the rounding of its direction.
EDGE_TOL = 1e-12
RENDER_INSTALL = 'pip install -e ".[render]"'  # the install command the docs give, from the clone


@dataclass(frozen=True)
class Partition:
    """Maps over a square grid of pursuer starts (NaN / "" inside the obstacle)."""

    evader: tuple[float, float]
    corner_angle: float
    xs: np.ndarray
    tracking_time: np.ndarray  # seconds, inf where the pursuer wins
    words: np.ndarray  # "word/terminal" on the (coarser) strategy grid
    word_xs: np.ndarray
    heading: np.ndarray  # (n, n, 2) unit initial velocity of the plan, 0 where it does not move


def compute_partition(
    evader: tuple[float, float],
    *,
    corner_angle: float = math.pi / 2,
    pursuer_speed: float = 1.0,
    evader_speed: float = 0.6,
    extent: float = 8.0,
    size: int = 200,
    word_size: int = 60,
) -> Partition:
    """Value on a size x size grid (vectorised) and words on a word_size grid (one plan each;
    word_size 0 computes the winner map alone)."""
    game = dict(corner_angle=corner_angle, pursuer_speed=pursuer_speed, evader_speed=evader_speed)
    xs = np.linspace(-extent, extent, size)
    gx, gy = np.meshgrid(xs, xs)
    blocked = in_obstacle(gx, gy, corner_angle) & (np.hypot(gx, gy) > 0)
    times = np.full(gx.shape, np.nan)
    free = ~blocked
    times[free] = tracking_time(np.stack([gx[free], gy[free]], -1), evader, **game).tracking_time
    wx = np.linspace(-extent, extent, word_size)
    words = np.full((word_size, word_size), "", dtype=object)
    heading = np.zeros((word_size, word_size, 2))
    for i, y in enumerate(wx):
        for j, x in enumerate(wx):
            if in_obstacle(x, y, corner_angle) and (x, y) != (0.0, 0.0):
                continue
            plan = plan_pursuit((x, y), evader, **game)
            words[i, j] = f"{plan.word}/{plan.terminal}" if plan.word else plan.terminal
            v = np.asarray(plan.velocity(0.0))
            n = float(np.hypot(*v))
            heading[i, j] = v / n if n > 0 else 0.0
    return Partition(
        (float(evader[0]), float(evader[1])), corner_angle, xs, times, words, wx, heading
    )


def evader_wins_colour_map() -> Colormap:
    """t_f* where the evader wins: dark red for an escape at once, salmon (never white) for late."""
    from matplotlib.colors import LinearSegmentedColormap

    stops = [colours.EVADER_WINS_SOON, colours.EVADER, colours.EVADER_WINS_LATE]
    return LinearSegmentedColormap.from_list("evader_wins", [colours.unit_rgb(c) for c in stops])


def draw_region(ax: Axes, corner_angle: float, extent: float, *, star: bool) -> None:
    """Fill the obstacle (dark grey) or S* (yellow, `star`) out past a view of half-width
    `extent`, in the colours of the env's render, and keep the view at that half-width."""
    start = 0.0 if star else math.pi
    arc = np.linspace(start, start + corner_angle, 33)
    reach = 2.0 * math.sqrt(2.0) * extent
    colour = colours.STAR if star else colours.OBSTACLE
    ax.fill(
        np.r_[0.0, reach * np.cos(arc)],
        np.r_[0.0, reach * np.sin(arc)],
        color=colours.unit_rgb(colour),
        lw=0,
        zorder=1.5,
    )
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)


def draw_winner_map(ax: Axes, part: Partition, norm: Normalize | None = None) -> QuadMesh:
    """Draw the winner-based map on `ax`: green where the pursuer wins, S* yellow, t_f* shaded in
    red where the evader wins (by `norm`, default 0 to the map's largest), the obstacle grey.
    Returns the red mesh (for a colour bar)."""
    from matplotlib.colors import ListedColormap

    t = part.tracking_time
    green = ListedColormap([colours.unit_rgb(colours.PURSUER_WINS)])
    ax.pcolormesh(part.xs, part.xs, np.where(np.isinf(t), 0.0, np.nan), cmap=green, shading="auto")
    finite = np.where(np.isfinite(t), t, np.nan)
    mesh = ax.pcolormesh(
        part.xs, part.xs, finite, cmap=evader_wins_colour_map(), norm=norm, shading="auto"
    )
    if norm is None:
        mesh.set_clim(0.0, max(float(np.nanmax(finite, initial=0.0)), 1e-9))
    extent = float(part.xs[-1])
    draw_region(ax, part.corner_angle, extent, star=True)
    draw_region(ax, part.corner_angle, extent, star=False)
    return mesh


def draw_strategy_map(ax: Axes, part: Partition) -> list[str]:
    """Draw the strategy-based map on `ax` in the fixed word colours, with the initial heading of
    every plan that moves; returns the keys shown (for the legend)."""
    from matplotlib.colors import ListedColormap

    keys = list(colours.WORD_COLOURS)
    code = np.full(part.words.shape, np.nan)
    shown = [k for k in keys if np.any(part.words == k)]
    for key in shown:
        code[part.words == key] = keys.index(key)
    cmap = ListedColormap([colours.unit_rgb(colours.word_colour(k)) for k in keys])
    ax.pcolormesh(
        part.word_xs,
        part.word_xs,
        code,
        cmap=cmap,
        vmin=-0.5,
        vmax=len(keys) - 0.5,
        shading="auto",
    )
    draw_region(ax, part.corner_angle, float(part.word_xs[-1]), star=False)
    step = max(1, part.word_xs.size // 25)
    wx = part.word_xs[::step]
    gx, gy = np.meshgrid(wx, wx)
    heading = part.heading[::step, ::step]
    words = part.words[::step, ::step]
    moving = (np.hypot(heading[..., 0], heading[..., 1]) > 0) & ~np.isin(words, [*MOTIONLESS, ""])
    ax.quiver(
        gx[moving],
        gy[moving],
        heading[..., 0][moving],
        heading[..., 1][moving],
        scale=40,
        width=0.002,
        zorder=2,
    )
    return shown


def word_label(key: str) -> str:
    """A legend entry for a "word/terminal" key: the key and what its terminal means."""
    if key in SPECIAL_MEANING:
        return SPECIAL_MEANING[key]
    terminal = key.rsplit("/", 1)[-1]
    return f"{key}: {TERMINAL_MEANING[terminal]}"


def draw_partition(part: Partition, path: Path) -> None:
    """Write the two maps side by side as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, (ax_w, ax_s) = plt.subplots(1, 2, figsize=(12, 6.6), layout="constrained")
    mesh = draw_winner_map(ax_w, part)
    fig.colorbar(mesh, ax=ax_w, label="t_f* (s) where the evader wins", shrink=0.8)
    ax_w.set_title("Who wins: green = pursuer reaches S* (yellow),\nred = evader, shaded by t_f*")
    shown = draw_strategy_map(ax_s, part)
    ax_s.set_title(
        "Optimal word / how the game ends;\narrows: the pursuer's initial heading (none: it waits)"
    )
    for ax in (ax_w, ax_s):
        start_marker(ax, part.evader, colours.EVADER, "evader start")
        ax.set_aspect("equal")
        ax.set_xlabel("pursuer start x")
        ax.set_ylabel("pursuer start y")
    handles = [
        *ax_s.get_legend_handles_labels()[0],
        *(
            Patch(color=colours.unit_rgb(colours.word_colour(k)), label=word_label(k))
            for k in shown
        ),
    ]
    fig.legend(handles=handles, fontsize=8, loc="outside lower center", ncol=4, frameon=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def start_marker(ax: Axes, point: Sequence[float], colour: colours.RGB, label: str = "") -> None:
    """A start as the env's render draws it: a ring (the agent's position now is a dot)."""
    ax.plot(
        *point,
        "o",
        mfc="white",
        mec=colours.unit_rgb(colour),
        mew=2,
        ms=8,
        label=label or None,
        zorder=4,
    )


def _missing_render_extra() -> str | None:
    """What to install, in one line, when matplotlib (the render extra's) cannot be imported."""
    try:
        importlib.import_module("matplotlib")
    except ImportError as error:
        return f"drawing the partition needs matplotlib ({error}); install it: {RENDER_INSTALL}"
    return None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m policies.partition",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--evader",
        nargs=2,
        type=float,
        default=(-1.0, math.sqrt(3.0)),
        metavar=("X", "Y"),
        help="evader start in free space inside the map (default: -1 1.732: distance 2, 120 deg)",
    )
    parser.add_argument(
        "--corner-angle",
        type=float,
        default=math.pi / 2,
        help="angle of the obstacle's corner in radians, in (0, pi) (default: pi/2)",
    )
    parser.add_argument(
        "--pursuer-speed", type=float, default=1.0, help="pursuer top speed, > 0 (default: 1)"
    )
    parser.add_argument(
        "--evader-speed", type=float, default=0.6, help="evader top speed, > 0 (default: 0.6)"
    )
    parser.add_argument(
        "--extent",
        type=float,
        default=8.0,
        help="half-width of the map in length units, > 0 (default: 8)",
    )
    parser.add_argument(
        "--size",
        type=int,
        default=200,
        help="grid points per side of the winner map, >= 2 (default: 200)",
    )
    parser.add_argument(
        "--word-size",
        type=int,
        default=60,
        help="grid points per side of the strategy map (one plan each), >= 2 (default: 60)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("reports/partition.png"),
        help="where to write the PNG (default: reports/partition.png)",
    )
    args = parser.parse_args(argv)
    missing = _missing_render_extra()
    if missing is not None:  # before any work: drawing is the last step
        parser.exit(2, f"{parser.prog}: error: {missing}\n")
    for name in ("size", "word_size"):
        if getattr(args, name) < 2:
            parser.error(f"--{name.replace('_', '-')} must be a whole number >= 2")
    if not (args.extent > 0 and math.isfinite(args.extent)):
        parser.error("--extent must be a positive finite length")
    evader = (args.evader[0], args.evader[1])
    if not max(abs(evader[0]), abs(evader[1])) <= args.extent:
        parser.error(
            f"--evader must lie inside the map, |x| and |y| <= --extent {args.extent:g}, "
            f"got {evader[0]:g} {evader[1]:g}"
        )
    try:
        check_parameters(args.corner_angle, args.pursuer_speed, args.evader_speed)
    except ValueError as err:
        parser.error(str(err))
    r_e = math.hypot(*evader)
    if r_e > 0 and float(distance_to_obstacle(*evader, args.corner_angle)) <= EDGE_TOL * r_e:
        parser.error(
            "--evader must lie in free space, not in the obstacle or on its edges (polar "
            "angles [pi, pi + corner angle]; the corner itself is allowed), "
            f"got {evader[0]:g} {evader[1]:g}"
        )
    try:
        part = compute_partition(
            evader,
            corner_angle=args.corner_angle,
            pursuer_speed=args.pursuer_speed,
            evader_speed=args.evader_speed,
            extent=args.extent,
            size=args.size,
            word_size=args.word_size,
        )
    except ValueError as err:
        parser.error(str(err))
    draw_partition(part, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
