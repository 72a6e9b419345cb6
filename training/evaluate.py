"""Play a pursuer against evaders and measure every episode against the game's value t_f*.

    python -m training.evaluate --pursuer analytic --evader plan_aware runs/.../model.zip \\
        --episodes 100 --winnable-starts --json reports/eval.json

Each player is a spec (see `training.common`): `analytic`, `analytic_feedback`, `star_seeking` for
the pursuer; `plan_aware`, `shadow_seeking`, `corner_rush`, `random` for an evader; or the path of
a saved model. Several evaders may be given; every one plays every start.

What is measured, exactly
-------------------------
* t_f*: `policies.plan_pursuit(pursuer start, evader start).tracking_time`, the longest time any
  pursuer can *guarantee* to keep the evader in sight (inf where the pursuer reaches S* in time and
  so wins), with the planner's optimal word and how the game ends (`terminal`).
* tracking time T: the game time at which the lost line of sight is first observed (`info["time"]`
  of the step that ends with outcome "escaped"; the break happened within the last dt). An episode
  that does not end in an escape (time-out, or the pursuer in S*, from where it sees for ever)
  counts the horizon H = max_cycles * dt: T is the pursuer's return (its tracking time within the
  horizon) plus the final step.
* ratio = T / t_f*, for the *rated* episodes: those with 0 < t_f* < H. Episodes where the planner
  says the pursuer wins (t_f* = inf) are not rated but counted (`pursuer_wins_by_value`); neither
  are those with t_f* >= H (`beyond_horizon`), where the horizon, not the players, ends the game.

How to read it
--------------
* Against the open-loop analytic pursuer no evader can break sight before t_f* (the paper's
  guarantee), so every ratio is >= 1 up to one step (dt / t_f*). An evader's `mean_ratio` says how
  close it comes to the best possible attack: 1.0 is optimal.
* For a pursuer, the `min_ratio` over the evader suite is its worst case: the analytic pursuer's is
  >= 1; a learned pursuer's tells how close it comes to that guarantee. With several evaders the
  `suite` entry takes, per start, the smallest ratio over the evaders.
* `escape_rate` is over all episodes, rated or not; `within_5_percent` is the fraction of rated
  episodes with |ratio - 1| <= 0.05; `median_ratio` is robust to the few starts where the evader
  does not escape at all (their ratio is H / t_f*, often 5 to 20).
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from corner_env import GameConfig, raw_env
from policies import plan_pursuit
from training.cli import fail, parse
from training.common import (
    EVADER_SUITE,
    GameArgs,
    WinnableRule,
    check_spec,
    draw_winnable_start,
    make_player,
)

Start = tuple[tuple[float, float], tuple[float, float]]


@dataclass
class EpisodeResult:
    """One episode, measured against the planner's value of its start."""

    evader: str
    pursuer_start: tuple[float, float]
    evader_start: tuple[float, float]
    outcome: str
    tracking_time: float
    tf_star: float
    word: str
    terminal: str
    ratio: float | None
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    """(pursuer x, y, evader x, y) after reset and after every step, when recorded."""


def draw_starts(
    config: GameConfig,
    episodes: int,
    seed: int,
    rule: WinnableRule | None = None,
) -> list[Start]:
    """`episodes` seeded random starts: start k is the env's `reset(seed=seed + k)`, or, given a
    `rule`, the k-th `draw_winnable_start(rng, config, rule)` of a generator seeded with `seed`
    (see `GameArgs.start_rule`)."""
    if episodes < 1:
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes}")
    if rule is not None:
        rng = np.random.default_rng(seed)
        return [draw_winnable_start(rng, config, rule)[:2] for _ in range(episodes)]
    game = raw_env(**asdict(config))
    starts = []
    for k in range(episodes):
        _, infos = game.reset(seed=seed + k)
        info = infos["pursuer"]
        starts.append((tuple(info["pursuer_position"]), tuple(info["evader_position"])))
    return starts


def read_starts(path: Path) -> list[Start]:
    """Starts from a JSON file: a list of {"pursuer": [x, y], "evader": [x, y]} (an evaluation's
    JSON, whose "episodes" have "pursuer_start" / "evader_start", works too)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"starts file {str(path)!r} cannot be read as JSON: {err}") from None
    items = data.get("episodes", data.get("starts")) if isinstance(data, dict) else data
    starts = []
    try:
        for item in items:
            # An evaluation's episodes also have "evader": the evader's name, not a position.
            p = item["pursuer_start"] if "pursuer_start" in item else item["pursuer"]
            e = item["evader_start"] if "evader_start" in item else item["evader"]
            starts.append(((float(p[0]), float(p[1])), (float(e[0]), float(e[1]))))
    except (TypeError, AttributeError, IndexError, KeyError, ValueError):
        raise ValueError(
            f'starts file {str(path)!r} must hold a list of {{"pursuer": [x, y], "evader": [x, y]}}'
        ) from None
    if not starts:
        raise ValueError(f"starts file {str(path)!r} holds no starts")
    return starts


def play_episode(
    game: raw_env,
    pursuer: Any,
    evader: Any,
    start: Start,
    *,
    evader_name: str = "",
    record: bool = False,
) -> EpisodeResult:
    """Play one episode of `pursuer` against `evader` from `start` and measure it."""
    config = game.config
    for player in (pursuer, evader):
        reset = getattr(player, "reset", None)
        if callable(reset):
            reset()
    observations, infos = game.reset(options={"pursuer": start[0], "evader": start[1]})
    plan = plan_pursuit(
        start[0],
        start[1],
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    trajectory = []
    info = infos["pursuer"]
    while True:
        if record:
            trajectory.append((*info["pursuer_position"], *info["evader_position"]))
        if not game.agents:
            break
        actions = {
            "pursuer": pursuer.act(observations["pursuer"]),
            "evader": evader.act(observations["evader"]),
        }
        observations, _, _, _, infos = game.step(actions)
        info = infos["pursuer"]
    tracked = info["time"] if info["outcome"] == "escaped" else config.horizon
    tf = plan.tracking_time
    rated = 0.0 < tf < config.horizon
    return EpisodeResult(
        evader=evader_name,
        pursuer_start=tuple(start[0]),
        evader_start=tuple(start[1]),
        outcome=info["outcome"],
        tracking_time=float(tracked),
        tf_star=float(tf),
        word=plan.word,
        terminal=plan.terminal,
        ratio=float(tracked / tf) if rated else None,
        trajectory=trajectory,
    )


def word_key(result: EpisodeResult) -> str:
    """The planner's word and terminal of the start, e.g. 'ST/bar', 'C-ST/corner'."""
    return f"{result.word or '-'}/{result.terminal}"


def summarize(results: Sequence[EpisodeResult], horizon: float) -> dict[str, Any]:
    """Aggregate figures of `results` (see the module docstring), overall and by word."""

    def block(rs: Sequence[EpisodeResult]) -> dict[str, Any]:
        ratios = [r.ratio for r in rs if r.ratio is not None]
        return {
            "episodes": len(rs),
            "escape_rate": sum(r.outcome == "escaped" for r in rs) / len(rs) if rs else None,
            "rated": len(ratios),
            "pursuer_wins_by_value": sum(math.isinf(r.tf_star) for r in rs),
            "beyond_horizon": sum(math.isfinite(r.tf_star) and r.tf_star >= horizon for r in rs),
            "mean_ratio": float(np.mean(ratios)) if ratios else None,
            "median_ratio": float(np.median(ratios)) if ratios else None,
            "min_ratio": float(np.min(ratios)) if ratios else None,
            "max_ratio": float(np.max(ratios)) if ratios else None,
            "within_5_percent": (
                float(np.mean(np.abs(np.asarray(ratios) - 1.0) <= 0.05)) if ratios else None
            ),
        }

    summary = block(results)
    words = sorted({word_key(r) for r in results if r.ratio is not None})
    summary["by_word"] = {w: block([r for r in results if word_key(r) == w]) for w in words}
    return summary


def suite_results(
    per_opponent: dict[str, list[EpisodeResult]], largest: bool = False
) -> list[EpisodeResult]:
    """Per start, the episode with the smallest ratio over the opponents (the pursuer's worst),
    or with `largest` the largest (an evader's worst over several pursuers)."""
    pick = max if largest else min
    worst = []
    for episodes in zip(*per_opponent.values(), strict=True):
        rated = [e for e in episodes if e.ratio is not None]
        worst.append(pick(rated, key=lambda e: e.ratio) if rated else episodes[0])
    return worst


def evaluate(
    pursuer: str,
    evaders: Sequence[str],
    config: GameConfig,
    starts: Sequence[Start],
    *,
    seed: int = 0,
    record: bool = False,
    players: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Play every start with `pursuer` against each of `evaders` (specs, or names of live players
    given in `players`); the report has per-evader episodes and summaries, and a `suite` summary
    when there are several evaders."""
    players = players or {}
    game = raw_env(**asdict(config))
    pursuer_player = players.get(pursuer) or make_player(pursuer, "pursuer", config, seed)
    per_evader: dict[str, list[EpisodeResult]] = {}
    for name in evaders:
        evader_player = players.get(name) or make_player(name, "evader", config, seed)
        per_evader[name] = [
            play_episode(game, pursuer_player, evader_player, s, evader_name=name, record=record)
            for s in starts
        ]
    report: dict[str, Any] = {
        "pursuer": pursuer,
        "evaders": list(evaders),
        "config": asdict(config),
        "summary": {n: summarize(r, config.horizon) for n, r in per_evader.items()},
        "episodes": per_evader,
    }
    if len(evaders) > 1:
        report["summary"]["suite"] = summarize(suite_results(per_evader), config.horizon)
    return report


def _fmt(value: float | None, width: int = 7) -> str:
    if value is None:
        return f"{'-':>{width}s}"
    return f"{value:{width}.3f}" if math.isfinite(value) else f"{'inf':>{width}s}"


def print_report(report: dict[str, Any], per_episode: bool = True, file: Any = None) -> None:
    """The report as text tables: per episode (optional), then aggregates, then by word."""
    file = file or sys.stdout
    if per_episode:
        print(
            f"{'evader':>16s} {'pursuer start':>15s} {'evader start':>15s} {'outcome':>15s} "
            f"{'T (s)':>7s} {'t_f*':>7s} {'word':>12s} {'ratio':>7s}",
            file=file,
        )
        for name, episodes in report["episodes"].items():
            for e in episodes:
                p = f"({e.pursuer_start[0]:5.2f},{e.pursuer_start[1]:5.2f})"
                q = f"({e.evader_start[0]:5.2f},{e.evader_start[1]:5.2f})"
                print(
                    f"{name[-16:]:>16s} {p:>15s} {q:>15s} {e.outcome:>15s} "
                    f"{_fmt(e.tracking_time)} {_fmt(e.tf_star)} {word_key(e):>12s} "
                    f"{_fmt(e.ratio)}",
                    file=file,
                )
    print(f"\npursuer: {report['pursuer']}", file=file)
    header = (
        f"{'evader':>32s} {'episodes':>8s} {'escapes':>7s} {'rated':>5s} {'mean':>7s} "
        f"{'median':>7s} {'min':>7s} {'max':>7s} {'<=5%':>7s}"
    )
    print(header, file=file)
    for name, s in report["summary"].items():
        rows = [(name, s)] + [(f"  {w}", b) for w, b in s["by_word"].items()]
        for label, b in rows:
            print(
                f"{label[-32:]:>32s} {b['episodes']:8d} {_fmt(b['escape_rate'])} {b['rated']:5d} "
                f"{_fmt(b['mean_ratio'])} {_fmt(b['median_ratio'])} {_fmt(b['min_ratio'])} "
                f"{_fmt(b['max_ratio'])} {_fmt(b['within_5_percent'])}",
                file=file,
            )


def to_json(report: dict[str, Any]) -> dict[str, Any]:
    """`report` with episodes as plain dicts and inf written as the string "inf" (JSON has none)."""

    def clean(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return "inf" if value > 0 else "-inf"
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        return value

    episodes = {
        n: [{k: v for k, v in asdict(e).items() if k != "trajectory" or v} for e in rs]
        for n, rs in report["episodes"].items()
    }
    return clean({**report, "episodes": episodes})


@dataclass
class EvaluateArgs:
    """Play a pursuer against evaders from seeded starts and compare tracking times with t_f*."""

    pursuer: str = "analytic"
    """The pursuer: analytic, analytic_feedback, star_seeking, or a saved model (.zip)."""
    evader: tuple[str, ...] = EVADER_SUITE
    """One or more evaders: plan_aware, shadow_seeking, corner_rush, random, or saved models."""
    episodes: int = 50
    """Random starts to play (ignored with --starts)."""
    seed: int = 0
    """Seed of the random starts (and of the random evader)."""
    starts: Path | None = None
    """JSON file of starts, a list of {"pursuer": [x, y], "evader": [x, y]}, instead of random."""
    json: Path | None = None
    """Where to write the full report as JSON."""
    per_episode: bool = True
    """Print the per-episode table, not only the aggregates."""
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        self.game.config()
        check_spec(self.pursuer, "pursuer")
        if not self.evader:
            raise ValueError("evader needs at least one evader")
        for spec in self.evader:
            check_spec(spec, "evader")
        if self.episodes < 1:
            raise ValueError(f"episodes must be a whole number >= 1, got {self.episodes}")


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = parse(EvaluateArgs, argv, __doc__)
    try:
        config = args.game.config()
        starts = (
            read_starts(args.starts)
            if args.starts is not None
            else draw_starts(config, args.episodes, args.seed, args.game.start_rule())
        )
        report = evaluate(args.pursuer, args.evader, config, starts, seed=args.seed)
    except ValueError as err:
        fail(str(err))
    print_report(report, per_episode=args.per_episode)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(to_json(report), indent=1))
        print(f"wrote {args.json}")
    return report


if __name__ == "__main__":
    main()
