"""Figures of learned agents: learning curves of the ratios to t_f*, paths over the partition.

    python -m training.plots curve runs/evader_*/eval.csv --out reports/curve.png
    python -m training.plots trajectories --pursuer analytic --evader runs/.../model.zip \\
        --episodes 4 --winnable-starts --out reports/trajectories.png

`curve` draws the mean, min and max ratio (and the escape rate) that a training run's evaluations
wrote to `eval.csv` against training steps, with the optimum, 1, marked. `trajectories` plays a few
episodes and draws each over the winner map of its evader start (the paper's Fig. 11: green where
the pursuer wins, red shaded by t_f* where the evader does), with both paths and where sight broke.
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from policies.partition import compute_partition, draw_winner_map
from training.cli import fail, parse
from training.common import GameArgs, check_spec, is_model_spec
from training.evaluate import EpisodeResult, draw_starts, evaluate, word_key

MAP_SIZE = 120  # grid points per side of a trajectory panel's winner map


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_curve(path: Path) -> dict[str, np.ndarray]:
    """The columns of an `eval.csv` as float arrays (empty cells are NaN)."""
    try:
        with Path(path).open() as f:
            rows = list(csv.DictReader(f))
    except OSError as err:
        raise ValueError(f"cannot read {str(path)!r}: {err}") from None
    if not rows or "timesteps" not in rows[0]:
        raise ValueError(f"{str(path)!r} is not an eval.csv with evaluations in it")
    return {k: np.array([float(r[k]) if r[k] else math.nan for r in rows]) for k in rows[0]}


def plot_curves(paths: Sequence[Path], out: Path, labels: Sequence[str] | None = None) -> Path:
    """Learning curves of one or more runs' `eval.csv` as a PNG at `out`."""
    plt = _pyplot()
    fig, (ax_r, ax_e) = plt.subplots(1, 2, figsize=(11, 4))
    for k, path in enumerate(paths):
        c = read_curve(path)
        label = labels[k] if labels else Path(path).parent.name
        (line,) = ax_r.plot(c["timesteps"], c["mean_ratio"], label=f"{label}: mean")
        ax_r.fill_between(
            c["timesteps"], c["min_ratio"], c["max_ratio"], color=line.get_color(), alpha=0.15
        )
        ax_r.plot(c["timesteps"], c["min_ratio"], "--", color=line.get_color(), lw=0.8)
        if "median_ratio" in c:
            ax_r.plot(
                c["timesteps"], c["median_ratio"], ":", color=line.get_color(), label="median"
            )
        ax_e.plot(c["timesteps"], c["escape_rate"], color=line.get_color(), label=label)
    ax_r.axhline(1.0, color="k", lw=0.8)
    ax_r.set_yscale("log")
    ax_r.set_xlabel("training steps")
    ax_r.set_ylabel("tracking time / t_f*")
    ax_r.set_title(
        "Ratio to t_f*: mean, dotted median, band min-max (1 = optimal evader)", fontsize=9
    )
    ax_r.legend(fontsize=7)
    ax_e.set_xlabel("training steps")
    ax_e.set_ylabel("escape rate")
    ax_e.set_ylim(-0.02, 1.02)
    ax_e.set_title("Episodes where sight broke")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def plot_trajectories(
    episodes: Sequence[EpisodeResult], game: dict[str, float], out: Path, title: str = ""
) -> Path:
    """Each episode (recorded) over the winner map of its evader start, as a PNG at `out`."""
    plt = _pyplot()
    n = len(episodes)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.4 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    for ax, e in zip(axes.ravel(), episodes, strict=False):
        path = np.asarray(e.trajectory)
        extent = max(4.0, float(np.abs(path).max()) + 1.0)
        part = compute_partition(e.evader_start, **game, extent=extent, size=MAP_SIZE, word_size=2)
        draw_winner_map(ax, part)
        # The obstacle: the wedge of polar angles [pi, pi + corner_angle], out past the view.
        arc = np.linspace(math.pi, math.pi + game["corner_angle"], 16)
        ax.fill(
            np.r_[0.0, 2 * extent * np.cos(arc)], np.r_[0.0, 2 * extent * np.sin(arc)], color="0.3"
        )
        ax.plot(path[:, 0], path[:, 1], "-", color="navy", lw=1.5, label="pursuer")
        ax.plot(path[:, 2], path[:, 3], "-", color="crimson", lw=1.5, label="evader")
        ax.plot(*path[0, :2], "o", color="navy")
        ax.plot(*path[0, 2:], "o", color="crimson")
        if e.outcome == "escaped":
            ax.plot([path[-1, 0], path[-1, 2]], [path[-1, 1], path[-1, 3]], ":", color="k")
        ratio = f"{e.ratio:.3f}" if e.ratio is not None else "-"
        tf = f"{e.tf_star:.2f}" if math.isfinite(e.tf_star) else "inf"
        ax.set_title(
            f"{word_key(e)}: T = {e.tracking_time:.2f} s, t_f* = {tf} s, ratio {ratio}\n"
            f"{e.outcome}",
            fontsize=8,
        )
        ax.set_xlim(-extent, extent)
        ax.set_ylim(-extent, extent)
        ax.set_aspect("equal")
    axes.ravel()[0].legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


@dataclass
class CurveArgs:
    """Learning curves from training runs' eval.csv files."""

    csv: tyro.conf.Positional[tuple[Path, ...]]
    """One or more eval.csv files (from runs/<run>/eval.csv)."""
    out: Path = Path("reports/curve.png")
    """Where to write the PNG."""

    def validate(self) -> None:
        """ValueError unless every file exists."""
        if not self.csv:
            raise ValueError("csv needs at least one eval.csv file")
        for path in self.csv:
            if not path.is_file():
                raise ValueError(f"csv: no file at {str(path)!r}")


@dataclass
class TrajectoryArgs:
    """Episodes of a pursuer against an evader drawn over the winner map of each start."""

    pursuer: str = "analytic"
    """The pursuer: analytic, analytic_feedback, star_seeking, or a saved model (.zip)."""
    evader: str = "plan_aware"
    """The evader: plan_aware, shadow_seeking, corner_rush, random, or a saved model (.zip)."""
    episodes: int = 3
    """Episodes (panels), from seeded random starts."""
    seed: int = 0
    """Seed of the starts."""
    out: Path = Path("reports/trajectories.png")
    """Where to write the PNG."""
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        self.game.config()
        check_spec(self.pursuer, "pursuer")
        check_spec(self.evader, "evader")
        if not 1 <= self.episodes <= 12:
            raise ValueError(f"episodes must be a whole number in [1, 12], got {self.episodes}")


def trajectories(args: TrajectoryArgs) -> Path:
    """Play and draw the episodes `args` asks for."""
    config = args.game.config()
    starts = draw_starts(config, args.episodes, args.seed, args.game.start_rule())
    report = evaluate(args.pursuer, [args.evader], config, starts, seed=args.seed, record=True)
    game = dict(
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    title = f"pursuer {_label(args.pursuer)} vs evader {_label(args.evader)}"
    return plot_trajectories(report["episodes"][args.evader], game, args.out, title)


def _label(spec: str) -> str:
    """A player's name for a title: a saved model is named by its run folder."""
    return f"{Path(spec).parent.name}/{Path(spec).name}" if is_model_spec(spec) else spec


def main(argv: Sequence[str] | None = None) -> Path:
    argv = list(argv) if argv is not None else sys.argv[1:]
    commands = {"curve": CurveArgs, "trajectories": TrajectoryArgs}
    if not argv or argv[0] not in commands:
        if argv and argv[0] in ("-h", "--help"):
            print(__doc__)
            raise SystemExit(0)
        fail(f"first argument must be one of {sorted(commands)}, got {argv[:1]}")
    command, rest = argv[0], argv[1:]
    args = parse(commands[command], rest, __doc__)
    try:
        if command == "curve":
            out = plot_curves(args.csv, args.out)
        else:
            out = trajectories(args)
    except ValueError as err:
        fail(str(err))
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
