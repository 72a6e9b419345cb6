"""The evaluation's edges that mutation testing (tools/mutation.py) found untested: a one-episode
evaluation, a report with no rated start, the tables' columns, a JSON file in a new folder."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from corner_env import GameConfig, raw_env
from policies.starts import WinnableRule, draw_winnable_start
from training.evaluation import evaluate
from training.evaluation.evaluate import (
    LONG_STARTS,
    EpisodeResult,
    EvaluateArgs,
    draw_starts,
    evader_table,
    player_labels,
    print_report,
    summarize,
    write_json,
)

CONFIG = GameConfig()


def test_one_episode_is_the_first_start_of_its_seed() -> None:
    _, infos = raw_env().reset(seed=7)
    info = infos["pursuer"]
    assert draw_starts(CONFIG, 1, 7) == [
        (tuple(info["pursuer_position"]), tuple(info["evader_position"]))
    ]
    rule = WinnableRule()
    first = draw_winnable_start(np.random.default_rng(7), CONFIG, rule)[:2]
    assert draw_starts(CONFIG, 1, 7, rule) == [first]
    with pytest.raises(ValueError, match="episodes must be a whole number >= 1, got 0"):
        draw_starts(CONFIG, 0, 7)


def test_a_report_without_a_rated_start_has_no_measures() -> None:
    # Every start a pursuer win by the planner's value (t_f* = inf): no ratio T / t_f* exists.
    won = EpisodeResult("e", (3.0, -3.0), (-1.0, 2.0), "timeout", 20.0, math.inf, "", "star", None)
    s = summarize([won, won], CONFIG.horizon)
    assert s["episodes"] == 2 and s["rated"] == 0 and s["pursuer_wins_by_value"] == 2
    measures = [k for k in s if k.endswith("_ratio") or k.startswith("share_")]
    assert len(measures) == 9 and all(s[k] is None for k in measures)
    assert s["by_word"] == {}


def test_table_columns_line_up_whatever_the_names() -> None:
    rng = np.random.default_rng(4)
    starts = [draw_winnable_start(rng, CONFIG)[:2] for _ in range(2)]
    report = evaluate.evaluate("analytic", ["plan_aware", "random"], CONFIG, starts)
    out = io.StringIO()
    print_report(report, per_episode=True, file=out)
    per_episode = out.getvalue().split("\n\n")[0].splitlines()
    assert len(per_episode) == 1 + 2 * len(starts)
    assert len({len(line) for line in per_episode}) == 1  # header and rows of one width
    # The evaders' table: every row's columns before the long starts' ' | ' end where the
    # header's do, entries and their indented words alike.
    table = evader_table(report, player_labels([report["pursuer"], *report["evaders"]]))
    rows = table[1:]
    assert len(rows) > 1 + len(report["evaders"])  # some word rows beside the entries
    assert len({len(line.split(" | ")[0]) for line in rows}) == 1


def test_json_report_goes_into_a_folder_it_creates(tmp_path: Path) -> None:
    path = tmp_path / "new" / "deeper" / "report.json"
    write_json({"ratio": 1.0}, path)
    assert json.loads(path.read_text()) == {"ratio": 1.0}


def test_beyond_horizon_counts_the_finite_values_past_the_horizon_only() -> None:
    def result(tf: float) -> EpisodeResult:
        ratio = 20.0 / tf if 0.0 < tf < 20.0 else None
        return EpisodeResult("e", (3.0, -3.0), (-1.0, 2.0), "timeout", 20.0, tf, "ST", "bar", ratio)

    s = summarize([result(tf) for tf in (2.0, 19.9, 20.0, 31.0, math.inf)], CONFIG.horizon)
    assert CONFIG.horizon == 20.0
    assert s["beyond_horizon"] == 2 and s["pursuer_wins_by_value"] == 1 and s["rated"] == 2


def test_one_episode_is_a_valid_request_and_none_is_not() -> None:
    EvaluateArgs(episodes=1).validate()
    with pytest.raises(ValueError, match="episodes must be a whole number >= 1, got 0"):
        EvaluateArgs(episodes=0).validate()


def test_one_evader_has_no_suite_and_the_long_starts_begin_at_one_second() -> None:
    start = draw_winnable_start(np.random.default_rng(4), CONFIG)[:2]
    report = evaluate.evaluate("analytic", ["corner_rush"], CONFIG, [start])
    assert set(report["summary"]) == {"corner_rush"}
    at_least = EpisodeResult("e", (3.0, -3.0), (-1.0, 2.0), "escaped", 1.0, 1.0, "ST", "bar", 1.0)
    assert LONG_STARTS == "tf_star_at_least_1s"
    assert summarize([at_least], CONFIG.horizon)[LONG_STARTS]["rated"] == 1  # t_f* = 1 s counts


def test_a_model_is_labelled_by_its_run_folder_and_file_however_deep() -> None:
    deep = "/home/someone/experiments/runs/evader_ppo__0__20260101/model.zip"
    labels = player_labels(["analytic", deep, "runs/pursuer_sac__3__x/best.zip"])
    assert labels == {
        "analytic": "analytic",
        deep: "evader_ppo__0__20260101/model.zip",
        "runs/pursuer_sac__3__x/best.zip": "pursuer_sac__3__x/best.zip",
    }
