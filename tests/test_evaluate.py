"""What the results tables rest on, with known answers: the ratio and its measures, the per-start
worst over the evader suite, the winnable rule, the scripted evaders, strict JSON, model names,
and the report's edges (one episode, no rated start, the tables' columns)."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from corner_env import GameConfig, raw_env
from policies import plan_pursuit, tracking_time
from policies.starts import WinnableRule, draw_winnable_start, winnable
from training.args import GameArgs
from training.evaluation import evaluate
from training.evaluation.evaluate import (
    LONG_STARTS,
    EpisodeResult,
    EvaluateArgs,
    draw_starts,
    evader_table,
    play_episode,
    player_labels,
    print_report,
    suite_results,
    summarize,
    write_json,
)
from training.players.registry import DEFAULT_EVADERS, make_player

CONFIG = GameConfig()
H = CONFIG.horizon


def episode(
    ratio: float | None, tf: float = 2.0, evader: str = "e", word: str = "ST"
) -> EpisodeResult:
    """A measured episode with the given ratio (T = ratio * t_f*)."""
    tracked = H if ratio is None else ratio * tf
    outcome = "escaped" if ratio is not None and tracked < H else "timeout"
    return EpisodeResult(evader, (3.0, -3.0), (-1.0, 2.0), outcome, tracked, tf, word, "bar", ratio)


class Standing:
    """A player that never moves. As the pursuer its shadow stays where it is, so an evader's
    best escape time is the closed form of docs/planner.md, D / v_e; as the evader it never escapes
    a pursuer that keeps it in sight."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        return np.zeros(2, np.float32)


# --------------------------------------------------------------------------------------------
# The measures


def test_measures_of_known_ratios() -> None:
    ratios = [0.8, 0.92, 0.97, 1.0, 1.04, 1.2, 3.0, 1.01, 0.95, 1.05]
    results = [episode(r) for r in ratios] + [episode(None, tf=math.inf)]
    s = summarize(results, H)
    ordered = sorted(ratios)
    assert s["episodes"] == 11 and s["rated"] == 10 and s["pursuer_wins_by_value"] == 1
    assert s["mean_ratio"] == pytest.approx(sum(ratios) / 10)
    assert s["median_ratio"] == pytest.approx((ordered[4] + ordered[5]) / 2)
    assert s["min_ratio"] == 0.8 and s["max_ratio"] == 3.0
    # Linear interpolation: the 5th percentile sits 0.45 of the way from the first to the second.
    assert s["p5_ratio"] == pytest.approx(ordered[0] + 0.45 * (ordered[1] - ordered[0]))
    assert s["p95_ratio"] == pytest.approx(ordered[8] + 0.55 * (ordered[9] - ordered[8]))
    assert s["share_at_most_1_05"] == pytest.approx(8 / 10)  # a pursuer's 1.2 and 3.0 excluded
    assert s["share_at_least_0_9"] == pytest.approx(9 / 10)  # only 0.8 below
    assert s["share_at_least_0_95"] == pytest.approx(8 / 10)  # 0.8, 0.92 below; 0.95 counts
    assert s["escape_rate"] == pytest.approx(10 / 11)


def test_long_starts_and_words_are_their_own_subsets() -> None:
    results = [episode(3.0, tf=0.3, word="ST"), episode(1.1, tf=2.0, word="ST")]
    results.append(episode(1.3, tf=4.0, word="ST-C-ST"))
    s = summarize(results, H)
    long = s["tf_star_at_least_1s"]
    assert long["rated"] == 2 and long["mean_ratio"] == pytest.approx(1.2)
    assert s["by_word"]["ST/bar"]["rated"] == 2 and s["by_word"]["ST-C-ST/bar"]["max_ratio"] == 1.3


def test_suite_entry_is_the_worst_per_start_for_the_pursuer() -> None:
    per_evader = {
        "a": [episode(1.2, evader="a"), episode(0.7, evader="a"), episode(None, evader="a")],
        "b": [episode(0.9, evader="b"), episode(1.5, evader="b"), episode(None, evader="b")],
    }
    worst = suite_results(per_evader)
    assert [e.ratio for e in worst] == [0.9, 0.7, None]
    assert [e.evader for e in worst[:2]] == ["b", "a"]
    # For an evader played against several pursuers its worst is its largest ratio.
    assert [e.ratio for e in suite_results(per_evader, largest=True)][:2] == [1.2, 1.5]


def test_evaluation_suite_row_is_the_minimum_over_the_evaders_it_played() -> None:
    rng = np.random.default_rng(5)
    starts = [draw_winnable_start(rng, CONFIG)[:2] for _ in range(6)]
    report = evaluate.evaluate("analytic", ["plan_aware", "random", "corner_rush"], CONFIG, starts)
    per_start = [
        min(report["episodes"][name][k].ratio for name in report["evaders"]) for k in range(6)
    ]
    suite = report["summary"]["suite"]
    assert suite["min_ratio"] == pytest.approx(min(per_start))
    assert suite["mean_ratio"] == pytest.approx(np.mean(per_start))
    # The random evader almost never escapes: a suite that took the best, not the worst, would
    # have a mean far above the plan-aware evader's.
    assert suite["mean_ratio"] <= report["summary"]["plan_aware"]["mean_ratio"] + 1e-12


def test_ratio_counts_the_horizon_when_the_evader_never_escapes() -> None:
    rng = np.random.default_rng(2)
    start = draw_winnable_start(rng, CONFIG)[:2]
    game = raw_env()
    result = play_episode(game, make_player("analytic", "pursuer", CONFIG), Standing(), start)
    tf = plan_pursuit(*start).tracking_time
    assert result.outcome in ("timeout", "pursuer_in_star")
    assert result.tracking_time == H and result.ratio == pytest.approx(H / tf)


# --------------------------------------------------------------------------------------------
# JSON and names


def _no_constants(name: str) -> None:
    raise AssertionError(f"JSON holds {name}")


def test_json_is_strict_and_marks_pursuer_wins_with_a_flag(tmp_path: Path) -> None:
    # The env's own starts: most are won by the pursuer (t_f* = inf).
    out = tmp_path / "e.json"
    evaluate.main(
        ["--no-winnable-starts", "--evader", "corner_rush", "--episodes", "12", "--json", str(out)]
    )
    data = json.loads(out.read_text(), parse_constant=_no_constants)
    episodes = data["episodes"]["corner_rush"]
    wins = [e for e in episodes if e["pursuer_wins_by_value"]]
    assert wins and len(wins) < len(episodes)
    for e in episodes:
        assert (e["tf_star"] is None) == e["pursuer_wins_by_value"]
        assert e["tf_star"] is None or isinstance(e["tf_star"], float)
        assert e["ratio"] is None or e["ratio"] == pytest.approx(e["tracking_time"] / e["tf_star"])
        assert not any(isinstance(v, str) and "inf" in v for v in e.values())
    assert data["summary"]["corner_rush"]["pursuer_wins_by_value"] == len(wins)


def test_json_refuses_an_infinity_left_in_a_report(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        evaluate.write_json({"x": math.inf}, tmp_path / "x.json")
    assert not (tmp_path / "x.json").exists()


def test_model_names_never_look_the_same() -> None:
    specs = [
        "analytic",
        "runs/selfplay__0__1/round_0_evader/model.zip",
        "runs/selfplay__0__1/round_1_evader/model.zip",
        "a/evader_ppo__0__2026/model.zip",
        "b/evader_ppo__0__2026/model.zip",
        "/home/someone/experiments/runs/evader_ppo__0__20260101/model.zip",
        "runs/pursuer_sac__3__x/best.zip",
    ]
    labels = player_labels(specs)
    assert labels["analytic"] == "analytic"
    # A model is its run folder and file, however deep the path.
    assert labels[specs[1]] == "round_0_evader/model.zip"
    assert labels[specs[2]] == "round_1_evader/model.zip"
    assert labels[specs[5]] == "evader_ppo__0__20260101/model.zip"
    assert labels[specs[6]] == "pursuer_sac__3__x/best.zip"
    assert labels[specs[3]] == specs[3] and labels[specs[4]] == specs[4]  # whole paths
    assert len(set(labels.values())) == len(specs)


def test_per_episode_table_is_off_by_default(capsys: pytest.CaptureFixture[str]) -> None:
    evaluate.main(["--evader", "plan_aware", "--episodes", "3", "--seed", "4"])
    quiet = capsys.readouterr().out
    evaluate.main(["--evader", "plan_aware", "--episodes", "3", "--seed", "4", "--per-episode"])
    loud = capsys.readouterr().out
    assert loud.count("escaped") == quiet.count("escaped") + 3
    assert "evaders against analytic" in quiet and "pursuer analytic: per start" in quiet


# --------------------------------------------------------------------------------------------
# Winnable starts


def _win_boundary(pursuer: tuple[float, float], direction: float) -> float:
    """By bisection, the evader's distance from the corner along `direction` beyond which the
    pursuer wins (the evader wins closer in)."""
    unit = np.array((math.cos(direction), math.sin(direction)))
    lo, hi = 1.0, 6.0
    assert not tracking_time(pursuer, tuple(lo * unit)).pursuer_wins
    assert tracking_time(pursuer, tuple(hi * unit)).pursuer_wins
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if tracking_time(pursuer, tuple(mid * unit)).pursuer_wins:
            hi = mid
        else:
            lo = mid
    return lo


def test_winnable_rule_margin_has_its_known_boundary() -> None:
    pursuer, direction = (4.0, -2.0), 2.2
    boundary = _win_boundary(pursuer, direction)
    step = CONFIG.evader_speed * CONFIG.dt
    unit = np.array((math.cos(direction), math.sin(direction)))
    p = np.array([pursuer])

    def accepted(distance: float, margin: int) -> bool:
        rule = WinnableRule(margin_steps=margin, min_value=0.0)
        return bool(winnable(p, tuple(distance * unit), CONFIG, rule)[0][0])

    # One step inside the boundary the evader wins, but not from two steps farther out.
    assert accepted(boundary - step, 0) and not accepted(boundary - step, 2)
    assert accepted(boundary - 2.1 * step, 2) and not accepted(boundary - 1.9 * step, 2)
    assert not accepted(boundary + 0.1 * step, 0)


def test_winnable_rule_least_value_has_its_known_boundary() -> None:
    rng = np.random.default_rng(0)
    p, e, t = draw_winnable_start(rng, CONFIG, WinnableRule(min_value=0.0))
    below, above = WinnableRule(min_value=t * 0.999), WinnableRule(min_value=t * 1.001)
    assert winnable(np.array([p]), e, CONFIG, below)[0][0]
    assert not winnable(np.array([p]), e, CONFIG, above)[0][0]


def test_drawn_winnable_starts_keep_the_rule() -> None:
    rng = np.random.default_rng(3)
    rule = WinnableRule()
    back = 1.0 + rule.margin_steps * CONFIG.evader_speed * CONFIG.dt
    for _ in range(60):
        p, e, t = draw_winnable_start(rng, CONFIG, rule)
        value = tracking_time(p, e)
        assert float(value.tracking_time) == pytest.approx(t)
        assert rule.min_value <= t < H and value.terminal in ("bar", "corner")
        r = math.hypot(*e)
        farther = (e[0] * (1 + (back - 1) / r), e[1] * (1 + (back - 1) / r))
        assert not tracking_time(p, farther).pursuer_wins


def test_winnable_starts_are_the_default_and_validated() -> None:
    assert GameArgs().start_rule() == WinnableRule()
    assert GameArgs(winnable_starts=False).start_rule() is None
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError, match="winnable_min_value must be a number of seconds"):
            WinnableRule(min_value=bad)
    with pytest.raises(ValueError, match="winnable_min_value must be below the horizon"):
        GameArgs(winnable_min_value=25.0).config()


def test_cli_rejects_a_least_value_beyond_the_horizon(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as err:
        evaluate.main(["--winnable-min-value", "20"])
    assert err.value.code == 2
    assert "winnable_min_value must be below the horizon of 20.0 s" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# The scripted evaders the pursuer's worst is taken over


def _shadow_distance(pursuer: tuple[float, float], evader: tuple[float, float]) -> float:
    """D(x) of docs/planner.md for a pursuer in the lower component of the default game
    (alpha = pi/2): the geodesic distance from the evader to the ray from the corner pointing away
    from x."""
    ray = math.atan2(pursuer[1], pursuer[0]) + math.pi
    delta = ray - math.atan2(evader[1], evader[0])
    return math.hypot(*evader) * math.sin(min(max(delta, 0.0), math.pi / 2))


STANDING_STARTS = [((2.0, -3.0), (1.0, 2.0)), ((4.0, -1.0), (-2.0, 1.0)), ((1.0, -4.0), (3.0, 3.0))]


@pytest.mark.parametrize(("pursuer", "evader"), STANDING_STARTS)
def test_shadow_seeking_evader_hides_from_a_standing_pursuer_in_d_over_ve(pursuer, evader) -> None:
    game = raw_env()
    player = make_player("shadow_seeking", "evader", CONFIG)
    result = play_episode(game, Standing(), player, (pursuer, evader))
    best = _shadow_distance(pursuer, evader) / CONFIG.evader_speed
    assert result.outcome == "escaped"
    assert best - 1e-9 <= result.tracking_time <= best + CONFIG.dt + 1e-9


@pytest.mark.parametrize(
    ("pursuer", "evader"), [((2.0, -3.0), (2.0, -1.0)), ((1.0, -4.0), (3.0, -1.0))]
)
def test_shadow_seeking_evader_runs_for_the_corner_when_the_shadow_is_behind_it(
    pursuer, evader
) -> None:
    """The shadow's boundary ray more than a right angle from the evader: the nearest shadow
    point is the corner, |e| away, and the evader escapes as the corner-rush evader does."""
    ray = math.atan2(pursuer[1], pursuer[0]) + math.pi
    assert ray - math.atan2(evader[1], evader[0]) > math.pi / 2
    player = make_player("shadow_seeking", "evader", CONFIG)
    result = play_episode(raw_env(), Standing(), player, (pursuer, evader))
    at_corner = math.hypot(*evader) / CONFIG.evader_speed
    assert result.outcome == "escaped"
    assert at_corner <= result.tracking_time <= at_corner + 2 * CONFIG.dt


@pytest.mark.parametrize(("pursuer", "evader"), STANDING_STARTS)
def test_corner_rush_evader_hides_at_the_corner(pursuer, evader) -> None:
    game = raw_env()
    player = make_player("corner_rush", "evader", CONFIG)
    result = play_episode(game, Standing(), player, (pursuer, evader), record=True)
    at_corner = math.hypot(*evader) / CONFIG.evader_speed
    assert result.outcome == "escaped"
    assert at_corner - CONFIG.dt <= result.tracking_time <= at_corner + 2 * CONFIG.dt
    # On the way it runs straight for the corner at top speed.
    path = np.array(result.trajectory)[:, 2:]
    steps = np.linalg.norm(np.diff(path[:10], axis=0), axis=1)
    np.testing.assert_allclose(steps, CONFIG.evader_speed * CONFIG.dt, rtol=1e-6)
    np.testing.assert_allclose(
        np.linalg.norm(path[:10], axis=1),
        math.hypot(*evader) - np.arange(10) * CONFIG.evader_speed * CONFIG.dt,
        atol=1e-9,
    )


def test_plan_aware_evader_escapes_the_analytic_pursuer_right_after_tf_star() -> None:
    rng = np.random.default_rng(11)
    game = raw_env()
    for _ in range(8):
        start = draw_winnable_start(rng, CONFIG)[:2]
        pursuer = make_player("analytic", "pursuer", CONFIG)
        result = play_episode(game, pursuer, make_player("plan_aware", "evader", CONFIG), start)
        assert result.outcome == "escaped"
        assert result.tf_star <= result.tracking_time <= result.tf_star + 2 * CONFIG.dt


def test_random_evader_runs_at_top_speed_and_repeats_its_seed() -> None:
    game = raw_env()
    start = ((2.0, -3.0), (1.0, 2.0))

    def path(seed: int) -> np.ndarray:
        player = make_player("random", "evader", CONFIG, seed)
        result = play_episode(game, Standing(), player, start, record=True)
        return np.array(result.trajectory)[:40, 2:]

    first, again, other = path(1), path(1), path(2)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    steps = np.linalg.norm(np.diff(first, axis=0), axis=1)
    np.testing.assert_allclose(steps, CONFIG.evader_speed * CONFIG.dt, rtol=1e-6)
    # A fresh direction every step: the headings are not all the same.
    headings = np.arctan2(*np.diff(first, axis=0).T[::-1])
    assert np.ptp(headings) > 1.0


def test_every_suite_evader_moves_at_top_speed_from_the_start() -> None:
    observations, _ = raw_env().reset(options={"pursuer": (2.0, -3.0), "evader": (1.0, 2.0)})
    for name in DEFAULT_EVADERS:
        action = make_player(name, "evader", CONFIG).act(observations["evader"])
        assert float(np.hypot(*action)) == pytest.approx(1.0, abs=1e-6), name


# --------------------------------------------------------------------------------------------
# Edges: one episode, no rated start, the tables' columns, a JSON file in a new folder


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
