"""Workspace partitions like the paper's Figs. 11, 13 and 14, as a PNG.

For one evader start: the winner-based map (who wins from each pursuer start, and t_f* where the
evader does) and the strategy-based map (the optimal word from each start) with the pursuer's
initial heading as a vector field.

    python -m policies.partition --evader -1 1.7 --out reports/partition.png
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from corner_env.geometry import in_obstacle
from policies.planner import plan_pursuit, tracking_time

if TYPE_CHECKING:  # matplotlib is the render extra's, imported only to draw
    from matplotlib.axes import Axes
    from matplotlib.collections import QuadMesh


@dataclass(frozen=True)
class Partition:
    """Maps over a square grid of pursuer starts (NaN / "" inside the obstacle)."""

    xs: np.ndarray
    tracking_time: np.ndarray  # seconds, inf where the pursuer wins
    words: np.ndarray  # "word/terminal" on the (coarser) strategy grid
    word_xs: np.ndarray
    heading: np.ndarray  # (n, n, 2) unit initial velocity of the plan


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
    """Value on a size x size grid (vectorised) and words on a word_size grid (one plan each)."""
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
    return Partition(xs, times, words, wx, heading)


def draw_winner_map(ax: Axes, part: Partition) -> QuadMesh:
    """Draw the winner-based map on `ax`: green where the pursuer wins, t_f* shaded in red
    elsewhere. Returns the red mesh (for a colour bar)."""
    t = part.tracking_time
    ax.pcolormesh(
        part.xs,
        part.xs,
        np.where(np.isinf(t), 1.0, np.nan),
        cmap="Greens",
        vmin=0,
        vmax=1.5,
        shading="auto",
    )
    finite = np.where(np.isfinite(t), t, np.nan)
    return ax.pcolormesh(part.xs, part.xs, finite, cmap="Reds_r", shading="auto")


def draw_partition(part: Partition, evader: tuple[float, float], path: Path) -> None:
    """Write the two maps side by side as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_w, ax_s) = plt.subplots(1, 2, figsize=(13, 6))
    mesh = draw_winner_map(ax_w, part)
    fig.colorbar(mesh, ax=ax_w, label="t_f* (s) where the evader wins")
    ax_w.set_title("Winner: green = pursuer reaches S*, red = evader (shade: t_f*)")
    keys = sorted(k for k in set(part.words.ravel()) if k)
    code = np.full(part.words.shape, np.nan)
    for k, key in enumerate(keys):
        code[part.words == key] = k
    cmap = plt.get_cmap("tab20", max(len(keys), 1))
    ax_s.pcolormesh(
        part.word_xs, part.word_xs, code, cmap=cmap, vmin=-0.5, vmax=len(keys) - 0.5, shading="auto"
    )
    for k, key in enumerate(keys):
        ax_s.plot([], [], "s", color=cmap(k), label=key)
    step = max(1, part.word_xs.size // 25)
    wx = part.word_xs[::step]
    ax_s.quiver(
        wx,
        wx,
        part.heading[::step, ::step, 0],
        part.heading[::step, ::step, 1],
        scale=40,
        width=0.002,
    )
    ax_s.legend(fontsize=7, loc="lower left")
    ax_s.set_title("Strategy: optimal word / how the game ends; arrows: initial heading")
    for ax in (ax_w, ax_s):
        ax.plot(*evader, "o", color="crimson", ms=8, label="evader")
        ax.set_aspect("equal")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument(
        "--evader",
        nargs=2,
        type=float,
        default=(-1.0, math.sqrt(3.0)),
        metavar=("X", "Y"),
        help="evader start (default: distance 2, angle 120 deg)",
    )
    parser.add_argument("--corner-angle", type=float, default=math.pi / 2)
    parser.add_argument("--pursuer-speed", type=float, default=1.0)
    parser.add_argument("--evader-speed", type=float, default=0.6)
    parser.add_argument("--extent", type=float, default=8.0, help="half-width of the map")
    parser.add_argument("--size", type=int, default=200, help="grid points per side (value map)")
    parser.add_argument("--word-size", type=int, default=60, help="grid points per side (words)")
    parser.add_argument("--out", type=Path, default=Path("reports/partition.png"))
    args = parser.parse_args(argv)
    for name in ("size", "word_size"):
        if getattr(args, name) < 2:
            parser.error(f"--{name.replace('_', '-')} must be a whole number >= 2")
    if not (args.extent > 0 and math.isfinite(args.extent)):
        parser.error("--extent must be a positive finite length")
    evader = (args.evader[0], args.evader[1])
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
    draw_partition(part, evader, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
