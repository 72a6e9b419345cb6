"""Play a pursuer against evaders and measure every episode against the game's value t_f*.

    python -m training.evaluation.evaluate --pursuer analytic \\
        --evader plan_aware runs/.../model.zip --episodes 100 --json reports/eval.json

Each player is a spec (see `training.players`): `analytic`, `analytic_feedback`, `star_seeking` for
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
* ratio = T / t_f*, for the *rated* episodes: those with 0 < t_f* < H, whether the evader escaped
  or not (then T = H). This is the one definition of the ratio in the project (the demo's, the
  benchmark's and the training logs' too). Episodes where the planner says the pursuer wins
  (t_f* = inf) are not rated but counted (`pursuer_wins_by_value`); neither are those with
  t_f* >= H (`beyond_horizon`), where the horizon, not the players, ends the game.

How to read it: each role its own measures
------------------------------------------
* Evaders (the table "evaders against ..."), lower is a better attack: against the open-loop
  analytic pursuer no evader can break sight before t_f* (the paper's guarantee), so every ratio
  is >= 1 up to one step (dt / t_f*), and 1.0 is the best possible attack. Escape rate, mean,
  median (robust to the few starts where the evader never escapes: their ratio is H / t_f*,
  often 5 to 20), 95th percentile, and the share of starts with ratio <= 1.05.
* The pursuer (the table "pursuer ..."), higher is better: per start the worst ratio over the
  evaders given (the JSON's `suite` entry, with several evaders), then its minimum, 5th
  percentile and the shares >= 0.9 and >= 0.95. The analytic pursuer's worst is >= 1; a learned
  pursuer's says how close it comes to that guarantee, and a ratio above 1 is no miss for it.
* Both tables repeat their measures on the starts with t_f* >= 1 s (one step of 0.05 s is at most
  5 % of their ratio) and split them by the planner's word and terminal (e.g. `ST/bar`).
  Percentiles are numpy's (linear interpolation).

With a finite sensing range (`--sensing-range`, `corner_env.config.Scenario`)
-----------------------------------------------------------------------
t_f* stays the value of the game with unlimited sensing: a pursuer that sees less can guarantee no
more, so t_f* bounds from above the tracking time any pursuer can guarantee in this game, and every
ratio is to that upper bound (below 1 is no longer a miss, for either role; the report says so).
The analytic players and the winnable starts solve only the unlimited game and refuse it, so such
an evaluation plays `star_seeking`, `corner_rush`, `random` or saved models, from the env's starts
(`--no-winnable-starts`).

The JSON (`--json`) holds every measure above for every entry, and the episodes; it is strict
JSON that pandas reads as it is: an infinite t_f* is written null beside the flag
`pursuer_wins_by_value`, a ratio that does not exist is null, an unlimited sensing range is left
out of the config (`GameConfig.to_record`), and no value is a string "inf".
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
from policies.starts import MIN_VALUE, WinnableRule, draw_winnable_start
from policies.value import SOLVED, check_solved
from training.args import GameArgs
from training.cli import fail, parse
from training.files import WriteError, read_json, write_text_atomically
from training.players.model_players import seeing_game
from training.players.registry import DEFAULT_EVADERS, check_spec, make_player
from training.players.specs import is_model_spec
from training.runs import check_output_file

Start = tuple[tuple[float, float], tuple[float, float]]
# Where a ratio counts as a near-optimal attack (evader) and as near the guarantee (pursuer).
EVADER_NEAR = 1.05
PURSUER_NEAR = (0.9, 0.95)
# The key of the summaries' subset of starts with t_f* >= MIN_VALUE seconds.
LONG_STARTS = f"tf_star_at_least_{MIN_VALUE:g}s"
WORD_WIDTH = 16  # the longest word and terminal, indented: "  ST-C-ST/corner"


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

    @property
    def pursuer_wins_by_value(self) -> bool:
        """Whether the planner says the pursuer wins from this start (t_f* = inf)."""
        return math.isinf(self.tf_star)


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
        check_solved(config, "the winnable rule (starts judged by t_f*)")
        rng = np.random.default_rng(seed)
        return [draw_winnable_start(rng, config, rule)[:2] for _ in range(episodes)]
    game = raw_env.from_config(config)
    starts = []
    for k in range(episodes):
        _, infos = game.reset(seed=seed + k)
        info = infos["pursuer"]
        starts.append((tuple(info["pursuer_position"]), tuple(info["evader_position"])))
    return starts


def read_starts(path: Path) -> list[Start]:
    """Starts from a JSON file: a list of {"pursuer": [x, y], "evader": [x, y]} (an evaluation's
    JSON, whose "episodes" have "pursuer_start" / "evader_start", works too)."""
    data = read_json(path, f"starts file {str(path)!r}")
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


def share_key(bound: float, at_least: bool) -> str:
    """The summaries' key of the share of rated ratios >= `bound` (or <= it), e.g.
    'share_at_least_0_9'."""
    return f"share_at_{'least' if at_least else 'most'}_{bound:g}".replace(".", "_")


def ratio_block(results: Sequence[EpisodeResult], horizon: float) -> dict[str, Any]:
    """Every measure of the module docstring over `results` (None where no ratio exists)."""
    ratios = np.array([r.ratio for r in results if r.ratio is not None], dtype=float)
    some = ratios.size > 0

    def stat(f: Any) -> float | None:
        return float(f(ratios)) if some else None

    block: dict[str, Any] = {
        "episodes": len(results),
        "escape_rate": (
            sum(r.outcome == "escaped" for r in results) / len(results) if results else None
        ),
        "rated": int(ratios.size),
        "pursuer_wins_by_value": sum(r.pursuer_wins_by_value for r in results),
        "beyond_horizon": sum(math.isfinite(r.tf_star) and r.tf_star >= horizon for r in results),
        "mean_ratio": stat(np.mean),
        "median_ratio": stat(np.median),
        "min_ratio": stat(np.min),
        "max_ratio": stat(np.max),
        "p5_ratio": stat(lambda x: np.percentile(x, 5)),
        "p95_ratio": stat(lambda x: np.percentile(x, 95)),
        share_key(EVADER_NEAR, False): stat(lambda x: np.mean(x <= EVADER_NEAR)),
    }
    for bound in PURSUER_NEAR:
        block[share_key(bound, True)] = stat(lambda x, b=bound: np.mean(x >= b))
    return block


def summarize(results: Sequence[EpisodeResult], horizon: float) -> dict[str, Any]:
    """Every measure of `results` (see the module docstring): overall, on the starts with
    t_f* >= MIN_VALUE (key `LONG_STARTS`), and by the planner's word and terminal."""
    summary = ratio_block(results, horizon)
    summary[LONG_STARTS] = ratio_block([r for r in results if r.tf_star >= MIN_VALUE], horizon)
    words = sorted({word_key(r) for r in results if r.ratio is not None})
    summary["by_word"] = {
        w: ratio_block([r for r in results if word_key(r) == w], horizon) for w in words
    }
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
    game = raw_env.from_config(config)
    pursuer_player = players.get(pursuer) or seeing_game(
        make_player(pursuer, "pursuer", config, seed), pursuer, config
    )
    per_evader: dict[str, list[EpisodeResult]] = {}
    for name in evaders:
        evader_player = players.get(name) or seeing_game(
            make_player(name, "evader", config, seed), name, config
        )
        per_evader[name] = [
            play_episode(game, pursuer_player, evader_player, s, evader_name=name, record=record)
            for s in starts
        ]
    report: dict[str, Any] = {
        "pursuer": pursuer,
        "evaders": list(evaders),
        "config": config.to_record(),
        "summary": {n: summarize(r, config.horizon) for n, r in per_evader.items()},
        "episodes": per_evader,
    }
    if len(evaders) > 1:
        report["summary"]["suite"] = summarize(suite_results(per_evader), config.horizon)
    return report


def player_labels(specs: Sequence[str]) -> dict[str, str]:
    """A name per spec for tables, never the same for two different specs: a scripted player's
    own name, a saved model's run folder and file (`evader_ppo__0__<stamp>/model.zip`), or its
    whole path where two models would share that."""
    short = {s: "/".join(Path(s).parts[-2:]) if is_model_spec(s) else s for s in specs}
    taken = [short[s] for s in dict.fromkeys(specs)]
    return {s: short[s] if taken.count(short[s]) == 1 else s for s in specs}


def cell(value: float | None, width: int = 7) -> str:
    """`value` to 3 decimals, right-aligned in `width` ('-' for None, as in the tables)."""
    if value is None:
        return f"{'-':>{width}s}"
    return f"{value:{width}.3f}" if math.isfinite(value) else f"{'inf':>{width}s}"


def _rows(name: str, summary: dict[str, Any]) -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """(label, measures on all starts, on the long starts): the entry, then its words."""
    rows = [(name, summary, summary[LONG_STARTS])]
    for word, block in summary["by_word"].items():
        rows.append((f"  {word}", block, None))
    return rows


def evader_table(report: dict[str, Any], labels: dict[str, str]) -> list[str]:
    """Lines of the evaders' measures (see the module docstring), one row per evader and word."""
    near = share_key(EVADER_NEAR, False)
    width = max(WORD_WIDTH, *(len(labels[n]) for n in report["evaders"]))
    lines = [
        f"evaders against {labels[report['pursuer']]}: ratio T / t_f*, lower is a better "
        f"attack (1 the best against the analytic pursuer); escaped and <=1.05 are shares",
        f"{'evader':<{width}s} {'episodes':>8s} {'escaped':>7s} {'rated':>5s} {'mean':>7s} "
        f"{'median':>7s} {'p95':>7s} {'<=1.05':>7s} | t_f*>={MIN_VALUE:g}s: {'rated':>5s} "
        f"{'mean':>7s} {'<=1.05':>7s}",
    ]
    for name in report["evaders"]:
        for label, b, long in _rows(labels[name], report["summary"][name]):
            tail = (
                f" | {'':9s}{long['rated']:5d} {cell(long['mean_ratio'])} {cell(long[near])}"
                if long is not None
                else ""
            )
            lines.append(
                f"{label:<{width}s} {b['episodes']:8d} {cell(b['escape_rate'])} {b['rated']:5d} "
                f"{cell(b['mean_ratio'])} {cell(b['median_ratio'])} {cell(b['p95_ratio'])} "
                f"{cell(b[near])}{tail}"
            )
    return lines


def pursuer_table(report: dict[str, Any], labels: dict[str, str]) -> list[str]:
    """Lines of the pursuer's measures on the per-start worst over the evaders, by word."""
    evaders = report["evaders"]
    summary = report["summary"]["suite" if len(evaders) > 1 else evaders[0]]
    at_09, at_095 = (share_key(b, True) for b in PURSUER_NEAR)
    over = ", ".join(labels[n] for n in evaders)
    lines = [
        f"pursuer {labels[report['pursuer']]}: per start the worst ratio T / t_f* over {over}; "
        f"higher is better (>= 1 is the analytic pursuer's guarantee)",
        f"{'starts':<{WORD_WIDTH}s} {'episodes':>8s} {'rated':>5s} {'worst':>7s} {'p5':>7s} "
        f"{'>=0.9':>7s} {'>=0.95':>7s} | t_f*>={MIN_VALUE:g}s: {'rated':>5s} {'worst':>7s} "
        f"{'>=0.9':>7s}",
    ]
    for label, b, long in _rows("all", summary):
        tail = (
            f" | {'':9s}{long['rated']:5d} {cell(long['min_ratio'])} {cell(long[at_09])}"
            if long is not None
            else ""
        )
        lines.append(
            f"{label:<{WORD_WIDTH}s} {b['episodes']:8d} {b['rated']:5d} {cell(b['min_ratio'])} "
            f"{cell(b['p5_ratio'])} {cell(b[at_09])} {cell(b[at_095])}{tail}"
        )
    return lines


def bound_note(config: GameConfig) -> str | None:
    """What the ratios are to in a game the value does not solve (see the module docstring), or
    None in the game it solves, where t_f* is the game's value."""
    if config.scenario == SOLVED:
        return None
    return (
        f"in {config.scenario}, t_f* is the value of {SOLVED}, an upper bound on the tracking "
        f"time a pursuer can guarantee here: every ratio is to that bound"
    )


def print_report(report: dict[str, Any], per_episode: bool = False, file: Any = None) -> None:
    """The report as text tables: per episode (optional), then each role's measures by word,
    after `bound_note` where there is one."""
    file = file or sys.stdout
    note = bound_note(GameConfig(**report["config"]))
    if note is not None:
        print(f"note: {note}", file=file)
    labels = player_labels([report["pursuer"], *report["evaders"]])
    if per_episode:
        width = max(len(labels[n]) for n in report["evaders"])
        print(
            f"{'evader':<{width}s} {'pursuer start':>15s} {'evader start':>15s} {'outcome':>15s} "
            f"{'T (s)':>7s} {'t_f*':>7s} {'word':>12s} {'ratio':>7s}",
            file=file,
        )
        for name, episodes in report["episodes"].items():
            for e in episodes:
                p = f"({e.pursuer_start[0]:5.2f},{e.pursuer_start[1]:5.2f})"
                q = f"({e.evader_start[0]:5.2f},{e.evader_start[1]:5.2f})"
                print(
                    f"{labels[name]:<{width}s} {p:>15s} {q:>15s} {e.outcome:>15s} "
                    f"{cell(e.tracking_time)} {cell(e.tf_star)} {word_key(e):>12s} "
                    f"{cell(e.ratio)}",
                    file=file,
                )
        print(file=file)
    print("\n".join([*evader_table(report, labels), "", *pursuer_table(report, labels)]), file=file)


def episode_json(result: EpisodeResult) -> dict[str, Any]:
    """One episode as strict JSON values: an infinite t_f* is null beside its flag."""
    record = {k: v for k, v in asdict(result).items() if k != "trajectory" or v}
    record["tf_star"] = None if result.pursuer_wins_by_value else result.tf_star
    record["pursuer_wins_by_value"] = result.pursuer_wins_by_value
    return record


def to_json(report: dict[str, Any]) -> dict[str, Any]:
    """`report` as strict JSON values (see the module docstring), episodes as plain dicts, with
    the tables' name of every player under "labels"."""
    episodes = {n: [episode_json(e) for e in rs] for n, rs in report["episodes"].items()}
    labels = player_labels([report["pursuer"], *report["evaders"]])
    return {**report, "labels": labels, "episodes": episodes}


def write_json(data: Any, path: Path) -> None:
    """`data` to `path` as strict JSON (a NaN or infinity left in it is a bug: ValueError),
    whole or not at all (`training.files.WriteError` where the disk refuses it)."""
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise WriteError(f"cannot write {str(path)!r}: {err.strerror or err}") from None
    write_text_atomically(path, text)


@dataclass
class EvaluateArgs:
    """Play a pursuer against evaders from seeded starts and compare tracking times with t_f*."""

    pursuer: str = "analytic"
    """The pursuer: analytic, analytic_feedback, star_seeking, or a saved model (.zip)."""
    evader: tuple[str, ...] = DEFAULT_EVADERS
    """One or more evaders: plan_aware, shadow_seeking, corner_rush, random, or saved models."""
    episodes: int = 50
    """Random starts to play (ignored with --starts)."""
    seed: int = 0
    """Seed of the random starts (and of the random evader)."""
    starts: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """JSON file of starts, a list of {"pursuer": [x, y], "evader": [x, y]}, instead of random."""
    json: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """Where to write the full report as JSON."""
    per_episode: bool = False
    """Also print one line per episode (400 lines for 100 starts and the four evaders)."""
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        self.game.config()
        check_spec(self.pursuer, "pursuer")
        if not self.evader:
            raise ValueError("evader needs at least one evader")
        for spec in self.evader:
            check_spec(spec, "evader")
        self.game.check_players({"pursuer": [self.pursuer], "evader": self.evader})
        if self.episodes < 1:
            raise ValueError(f"episodes must be a whole number >= 1, got {self.episodes}")
        if self.json is not None:  # before the evaluation, not after it
            check_output_file(self.json, "json")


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
        try:
            write_json(to_json(report), args.json)
        except WriteError as err:
            fail(str(err))  # the folder went away or the disk filled during the evaluation
        print(f"wrote {args.json}")
    return report


if __name__ == "__main__":
    main()
