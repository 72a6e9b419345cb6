"""Figures of learned agents: learning curves of the ratios to t_f*, paths over the partition.

    python -m training.evaluation.plots curve runs/evader_*/eval.csv --out reports/curve.png
    python -m training.evaluation.plots trajectories --pursuer analytic \\
        --evader runs/.../model.zip --episodes 4 --winnable-starts --out reports/trajectories.png

`curve` draws the mean, min and max ratio (and the escape rate) that a training run's evaluations
wrote to `eval.csv` against training steps, with the optimum, 1, marked. `trajectories` plays a few
episodes and draws each over the winner map of its evader start (the paper's Fig. 11: green where
the pursuer wins, red shaded by t_f* where the evader does), with both paths and where sight broke;
starts with t_f* of at least a second (where one step of dt is at most 5 %) are shown, the typical
one first. Each command lists its options: `curve --help`, `trajectories --help`.
"""

from __future__ import annotations

import csv
import math
import sys
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import tyro

from corner_env import GameConfig, colours
from policies.partition import compute_partition, draw_winner_map, start_marker
from training.args import GameArgs
from training.cli import fail, parse
from training.evaluation.evaluate import EpisodeResult, draw_starts, evaluate, word_key
from training.players.registry import check_spec
from training.players.specs import is_model_spec

if TYPE_CHECKING:  # matplotlib is the render extra's, imported only to draw
    from matplotlib.figure import Figure

MAP_SIZE = 120  # grid points per side of a trajectory panel's winner map
SHOWN_FIRST_TF = 1.0  # seconds: starts with at least this t_f* come first in a trajectory figure
CANDIDATES_PER_PANEL = 2  # episodes played per panel, to find starts with such a t_f*
MAX_PANELS_PER_ROW = 5
TITLE_SIZE = 14  # points, of a trajectory figure's title
LEGEND_ENTRIES = 9  # of a trajectory figure: the paths' five, the background's four
# Ratio ticks on a log axis, most wanted first; a tick is kept if it is far enough from the ones
# kept before it, so that near 1 the axis reads 1.1 and 1.5, and further up 10 and 100.
RATIO_TICKS = (1, 10, 100, 1000, 2, 5, 20, 50, 200, 500, 1.5, 3, 0.5, 0.2, 0.1, 1.2, 1.1, 1.05)
RATIO_TICK_GAP = 1 / 14  # of the axis' span in decades: the least distance between two ticks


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


def evaluations_note(curve: dict[str, np.ndarray]) -> str:
    """How many evaluations a curve has and on how many rated starts each, for its legend: with
    a few dozen starts a point moves by chance from one evaluation to the next."""
    note = f"{len(curve['timesteps'])} evaluations"
    rated = curve.get("rated")
    if rated is None or not np.isfinite(rated).all():
        return note
    low, high = int(rated.min()), int(rated.max())
    return f"{note} of {low if low == high else f'{low} to {high}'} rated starts each"


def plot_curves(paths: Sequence[Path], out: Path, labels: Sequence[str] | None = None) -> Path:
    """`curve_figure` as a PNG at `out`."""
    fig = curve_figure(paths, labels)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    _pyplot().close(fig)
    return out


def curve_figure(paths: Sequence[Path], labels: Sequence[str] | None = None) -> Figure:
    """Learning curves of one or more runs' `eval.csv`: the ratio to t_f* (mean, median, min and
    the band from min to max) and the escape rate against training steps."""
    plt = _pyplot()
    fig, (ax_r, ax_e) = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    from matplotlib.ticker import FuncFormatter

    # The optimum thin and under everything: a good evader's min line runs along it.
    ax_r.axhline(1.0, color="0.3", lw=0.8, zorder=0.5, label="optimum, 1")
    lowest = 1.0
    for k, path in enumerate(paths):
        c = read_curve(path)
        label = labels[k] if labels else Path(path).parent.name
        (line,) = ax_r.plot(
            c["timesteps"],
            c["mean_ratio"],
            "o-",
            ms=4,
            label=f"{label}: mean ({evaluations_note(c)})",
            zorder=3,
        )
        colour = line.get_color()
        lowest = min(lowest, float(np.nanmin(c["min_ratio"], initial=1.0)))
        ax_r.fill_between(
            c["timesteps"],
            c["min_ratio"],
            c["max_ratio"],
            color=colour,
            alpha=0.15,
            label=f"{label}: min to max",
        )
        ax_r.plot(c["timesteps"], c["min_ratio"], "--", color=colour, lw=1.4, label=f"{label}: min")
        if "median_ratio" in c:
            ax_r.plot(
                c["timesteps"],
                c["median_ratio"],
                ":",
                color=colour,
                lw=1.4,
                label=f"{label}: median",
            )
        ax_e.plot(
            c["timesteps"],
            c["escape_rate"],
            "o-",
            ms=4,
            color=colour,
            label=label,
        )
    ax_r.set_yscale("log")
    # Room below the lowest ratio, so that a min line at 1 does not run along the frame.
    ax_r.set_ylim(bottom=lowest / 1.12)
    ratio_ticks(ax_r)
    for ax in (ax_r, ax_e):
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}"))
    ax_r.set_xlabel("training steps")
    ax_r.set_ylabel("tracking time / t_f* (log scale)")
    ax_r.set_title("Ratio to t_f* at each evaluation (1 = optimal evader)")
    ax_r.legend(fontsize=9)
    ax_e.set_xlabel("training steps")
    ax_e.set_ylabel("escape rate")
    ax_e.set_ylim(-0.02, 1.02)
    ax_e.set_title("Share of episodes where sight broke")
    ax_e.legend(fontsize=9)
    return fig


def ratio_ticks(ax: Any) -> list[float]:
    """Label a log-scaled ratio axis at round ratios (1.1, 1.5, 2, 10, ...) chosen by
    RATIO_TICKS' order and spacing, instead of powers of ten alone; returns the ticks."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    low, high = ax.get_ylim()
    span = math.log10(high / low)
    kept: list[float] = []
    for tick in RATIO_TICKS:
        far = all(abs(math.log10(tick / other)) >= RATIO_TICK_GAP * span for other in kept)
        if low <= tick <= high and far:
            kept.append(tick)
    kept.sort()
    ax.yaxis.set_major_locator(FixedLocator(kept))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_locator(NullLocator())
    return kept


def panel_grid(n: int) -> tuple[int, int]:
    """Rows and columns for n panels, at most MAX_PANELS_PER_ROW wide and no more rows than
    columns: the fewest cells left over (none or one up to 12 panels; one holds the legend),
    then the fewest rows."""
    if n < 1:
        raise ValueError(f"n must be a whole number >= 1, got {n}")
    shapes = [(math.ceil(n / cols), cols) for cols in range(1, MAX_PANELS_PER_ROW + 1)]
    shapes = [(rows, cols) for rows, cols in shapes if rows <= cols] or [shapes[-1]]
    return min(shapes, key=lambda shape: (shape[0] * shape[1] - n, shape[0]))


def plot_trajectories(
    episodes: Sequence[EpisodeResult], config: GameConfig, out: Path, title: str = ""
) -> Path:
    """`trajectory_figure` as a PNG at `out`."""
    fig = trajectory_figure(episodes, config, title)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    _pyplot().close(fig)
    return out


def trajectory_figure(
    episodes: Sequence[EpisodeResult], config: GameConfig, title: str = ""
) -> Figure:
    """Each episode (recorded) over the winner map of its evader start: the same extent in every
    panel and one t_f* colour bar for all of them."""
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.patheffects import withStroke

    plt = _pyplot()
    n = len(episodes)
    if n < 1:
        raise ValueError("episodes must hold at least one recorded episode")
    rows, cols = panel_grid(n)
    paths = [np.asarray(e.trajectory) for e in episodes]
    extent = max(4.0, *(float(np.abs(path).max()) + 1.0 for path in paths))
    game = dict(
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    parts = [
        compute_partition(e.evader_start, **game, extent=extent, size=MAP_SIZE, word_size=0)
        for e in episodes
    ]
    longest = max(
        float(np.nanmax(np.where(np.isfinite(p.tracking_time), p.tracking_time, 0.0)))
        for p in parts
    )
    norm = Normalize(0.0, max(longest, 1e-9))
    # The legend's columns: as many as the panels' width holds (it sits in the spare cell when
    # there is one); its rows and the title's lines get their height on top of the panels'.
    legend_columns = {1: 2, 2: 3}.get(cols, 5)
    legend_rows = 0 if rows * cols > n else math.ceil(LEGEND_ENTRIES / legend_columns) + 1
    width = 4.2 * cols + 1.4
    title = textwrap.fill(title, int(width * 72 / (TITLE_SIZE * 0.6))) if title else ""
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(width, 4.4 * rows + 0.3 * legend_rows + 0.3 * title.count("\n") + 0.9),
        squeeze=False,
        layout="constrained",
    )
    outline = [withStroke(linewidth=3.5, foreground="white")]  # paths read over any shade
    pursuer, evader = colours.unit_rgb(colours.PURSUER), colours.unit_rgb(colours.EVADER)
    mesh = None
    for k, (ax, e, path, part) in enumerate(
        zip(axes.ravel(), episodes, paths, parts, strict=False)
    ):
        mesh = draw_winner_map(ax, part, norm)
        for xy, colour in ((path[:, :2], colours.PURSUER), (path[:, 2:], colours.EVADER)):
            ax.plot(
                *xy.T, "-", color=colours.unit_rgb(colour), lw=1.6, path_effects=outline, zorder=3
            )
            start_marker(ax, xy[0], colour)
            ax.plot(*xy[-1], "o", color=colours.unit_rgb(colour), mec="white", ms=7, zorder=4)
        if e.outcome == "escaped":
            ax.plot(path[-1, 0::2], path[-1, 1::2], ":", color="k", lw=1.5, zorder=3)
        ratio = f", ratio {e.ratio:.3f}" if e.ratio is not None else ""
        tf = f"{e.tf_star:.2f} s" if math.isfinite(e.tf_star) else "inf"
        if e.outcome == "escaped":
            ending = f"escaped at {e.tracking_time:.2f} s"
        else:
            ending = f"no escape ({e.outcome}): T = {e.tracking_time:.2f} s"
        ax.set_title(f"{k + 1}. {word_key(e)}, t_f* = {tf}\n{ending}{ratio}", fontsize=12)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=10)
        ax.set_xlabel("x", fontsize=11)
        ax.set_ylabel("y", fontsize=11)
    spare = axes.ravel()[n:]
    for ax in spare:
        ax.axis("off")
    handles = [
        Line2D([], [], color=pursuer, lw=1.6, label="pursuer"),
        Line2D([], [], color=evader, lw=1.6, label="evader"),
        Line2D([], [], ls="", marker="o", mfc="white", mec="0.2", mew=2, ms=8, label="start"),
        Line2D([], [], ls="", marker="o", color="0.2", ms=6, label="end"),
        Line2D([], [], color="k", ls=":", lw=1.5, label="sight broke"),
    ]
    # The background of a panel: who wins from each pursuer start, its evader start fixed.
    handles += [
        Patch(color=colours.unit_rgb(colours.PURSUER_WINS), label="pursuer wins from there"),
        Patch(color=colours.unit_rgb(colours.EVADER), label="evader wins (t_f*: colour bar)"),
        Patch(color=colours.unit_rgb(colours.STAR), label="star region S*"),
        Patch(color=colours.unit_rgb(colours.OBSTACLE), label="obstacle"),
    ]
    legend = {
        "handles": handles,
        "title": "background: the winner if the pursuer started there",
        "fontsize": 11,
        "title_fontsize": 11,
    }
    if spare.size:
        spare[0].legend(**legend, loc="center", frameon=False)
    else:
        fig.legend(**legend, loc="outside lower center", ncol=legend_columns)
    bar = fig.colorbar(mesh, ax=axes.ravel().tolist(), shrink=0.8)
    bar.set_label("t_f* (s) where the evader wins", fontsize=11)
    bar.ax.tick_params(labelsize=10)
    if title:
        fig.suptitle(title, fontsize=TITLE_SIZE)
    return fig


def representative(episodes: Sequence[EpisodeResult], n: int) -> list[EpisodeResult]:
    """n of `episodes` for a trajectory figure: those whose t_f* is finite and at least
    SHOWN_FIRST_TF first (there one step of dt is a small part of the game), each group in its
    order, but for the first panel: the telling episode whose ratio is nearest (in log) to their
    median ratio, the typical episode."""
    telling = [e for e in episodes if math.isfinite(e.tf_star) and e.tf_star >= SHOWN_FIRST_TF]
    rest = [e for e in episodes if e not in telling]
    rated = [e for e in telling if e.ratio is not None and e.ratio > 0]
    if rated:
        middle = math.log(float(np.median([e.ratio for e in rated])))
        typical = min(rated, key=lambda e: abs(math.log(e.ratio) - middle))
        telling = [typical, *(e for e in telling if e is not typical)]
    return [*telling, *rest][:n]


@dataclass
class CurveArgs:
    """Learning curves from training runs' eval.csv files."""

    csv: tyro.conf.Positional[tuple[Path, ...]]
    """One or more eval.csv files (from runs/<run>/eval.csv)."""
    out: Path = Path("reports/curve.png")
    """Where to write the PNG."""
    labels: tuple[str, ...] = ()
    """The runs' names in the legend, one per file (default: each file's run folder)."""

    def validate(self) -> None:
        """ValueError unless every file exists and labels, if given, name each."""
        if not self.csv:
            raise ValueError("csv needs at least one eval.csv file")
        if self.labels and len(self.labels) != len(self.csv):
            raise ValueError(
                f"labels must name each of the {len(self.csv)} files, got {len(self.labels)}"
            )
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
    """Episodes (panels), from seeded random starts; those with t_f* >= 1 s first."""
    seed: int = 0
    """Seed of the starts."""
    out: Path = Path("reports/trajectories.png")
    """Where to write the PNG."""
    title: str = ""
    """Title of the figure (default: the two players, a saved model by its run folder)."""
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        self.game.config()
        check_spec(self.pursuer, "pursuer")
        check_spec(self.evader, "evader")
        self.game.check_players({"pursuer": [self.pursuer], "evader": [self.evader]})
        if not 1 <= self.episodes <= 12:
            raise ValueError(f"episodes must be a whole number in [1, 12], got {self.episodes}")


def trajectories(args: TrajectoryArgs) -> Path:
    """Play and draw the episodes `args` asks for."""
    import torch

    # One torch thread for a saved model's moves: torch's own threads fight the env for two
    # cores, many times slower.
    torch.set_num_threads(1)
    config = args.game.config()
    starts = draw_starts(
        config, CANDIDATES_PER_PANEL * args.episodes, args.seed, args.game.start_rule()
    )
    report = evaluate(args.pursuer, [args.evader], config, starts, seed=args.seed, record=True)
    shown = representative(report["episodes"][args.evader], args.episodes)
    title = (
        args.title or f"{_label(args.pursuer, 'pursuer')} against {_label(args.evader, 'evader')}"
    )
    return plot_trajectories(shown, config, args.out, title)


def _label(spec: str, role: str) -> str:
    """A player's name for a title: a saved model by its run folder (the folder, not the path)."""
    if is_model_spec(spec):
        return f"learned {role} ({Path(spec).parent.name})"
    return f"{spec} {role}"


def main(argv: Sequence[str] | None = None) -> Path:
    argv = list(argv) if argv is not None else sys.argv[1:]
    commands = {"curve": CurveArgs, "trajectories": TrajectoryArgs}
    if not argv or argv[0] not in commands:
        if argv and argv[0] in ("-h", "--help"):
            choices = ",".join(commands)
            print(f"usage: python -m training.evaluation.plots {{{choices}}} [OPTIONS]\n")
            print(__doc__)
            raise SystemExit(0)
        fail(f"first argument must be one of {sorted(commands)}, got {argv[:1]}")
    command, rest = argv[0], argv[1:]
    args = parse(commands[command], rest, __doc__)
    try:
        if command == "curve":
            out = plot_curves(args.csv, args.out, args.labels or None)
        else:
            out = trajectories(args)
    except ValueError as err:
        fail(str(err))
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
