"""The score-card tool's shipped suites (pinned by checksum, winnable, reproducible) and its cards,
checked against a second computation from the card's own episodes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from policies import plan_pursuit
from training import train_evader
from training.evaluation import score_cards
from training.evaluation.score_cards import (
    RECIPES,
    Suite,
    draw_suite,
    file_checksum,
    markdown,
    read_suite,
    score,
    suite_path,
)

# Scores on a suite compare across versions only while its starts stay the same: a new draw is a
# new `version` in the file and a new checksum here.
CHECKSUMS = {
    "default": "9bf7bef33d094dc58adfbdbb32abba5a7c4f2827bca624531f0895d18bbfcd79",
    "angles": "2d06d08f4e341511125ab96ab2e232b891b109a1aac4cc33488e93bf338626b3",
    "speeds": "b3cfe8b2c3c47a9015e0cea15a5e37368854f8397255299731f2ceccc74178db",
}
# Each suite's game parameters per start: (corner angle range, evader speed range).
RANGES = {
    "default": ((math.pi / 2, math.pi / 2), (0.6, 0.6)),
    "angles": ((0.5, 2.5), (0.6, 0.6)),
    "speeds": ((math.pi / 2, math.pi / 2), (0.3, 1.3)),
}


def head(name: str, n: int) -> Suite:
    """The first `n` starts of a shipped suite."""
    return read_suite(name, first=n)


@pytest.mark.parametrize("name", sorted(CHECKSUMS))
def test_suite_files_are_pinned(name: str) -> None:
    assert file_checksum(suite_path(name)) == CHECKSUMS[name], (
        f"{suite_path(name)} changed: scores on it no longer compare with earlier ones; "
        f"ship a new draw as a new version"
    )


def test_every_suite_has_a_recipe_and_a_file() -> None:
    assert sorted(RECIPES) == sorted(CHECKSUMS)
    with pytest.raises(ValueError, match=r"suite must be one of \['angles', 'default', 'speeds'\]"):
        suite_path("hard")


@pytest.mark.parametrize("name", sorted(CHECKSUMS))
def test_suites_hold_winnable_starts_of_their_games(name: str) -> None:
    suite = read_suite(name)
    assert suite.name == name and suite.version == 1 and len(suite.starts) == 300
    (a_lo, a_hi), (v_lo, v_hi) = RANGES[name]
    for s in suite.starts:
        c = s.config
        assert a_lo <= c.corner_angle <= a_hi and v_lo <= c.evader_speed <= v_hi
        assert c.pursuer_speed == 1.0 and c.dt == 0.05 and c.horizon == 20.0
        # The planner still gives the value the start was drawn with: scores stay comparable.
        plan = plan_pursuit(
            s.pursuer,
            s.evader,
            corner_angle=c.corner_angle,
            pursuer_speed=c.pursuer_speed,
            evader_speed=c.evader_speed,
        )
        assert plan.tracking_time == pytest.approx(s.tf_star, rel=1e-9), (name, s)
        assert (plan.word, plan.terminal) == (s.word, s.terminal)
        assert 1.0 <= s.tf_star < c.horizon and s.terminal in ("bar", "corner")
    # The games differ from start to start where the suite says so.
    angles = {s.config.corner_angle for s in suite.starts}
    speeds = {s.config.evader_speed for s in suite.starts}
    assert (len(angles) > 250) == (name == "angles") and (len(speeds) > 250) == (name == "speeds")


@pytest.mark.parametrize("name", sorted(CHECKSUMS))
def test_a_new_draw_repeats_the_shipped_starts(name: str) -> None:
    """The same games and starts, bit for bit, and the same plans; t_f* to 1e-12, since the
    planner's last bit follows the installed numpy's math functions (a fresh install, numpy 2.4.6,
    moved one start's t_f* by an ulp, on this version's code and the last one's alike), and the
    suite's starts, not a recomputed t_f*, are what the checksums pin."""
    shipped = json.loads(suite_path(name).read_text())
    again = json.loads(json.dumps(draw_suite(name, 4)))  # as written: tuples become lists
    for new, old in zip(again["starts"], shipped["starts"][:4], strict=True):
        assert new["tf_star"] == pytest.approx(old["tf_star"], rel=1e-12, abs=0.0)
        assert {k: v for k, v in new.items() if k != "tf_star"} == {
            k: v for k, v in old.items() if k != "tf_star"
        }
    assert len(again["starts"]) == 4
    # `drawn_by` names the function that drew the file, which has moved since.
    assert {k: v for k, v in again.items() if k not in ("starts", "drawn_by")} == {
        k: v for k, v in shipped.items() if k not in ("starts", "drawn_by")
    }


def test_a_bad_suite_file_is_refused_by_name(tmp_path: Path) -> None:
    (tmp_path / "default.json").write_text('{"name": "default", "starts": [{"pursuer": [1]}]}')
    with pytest.raises(ValueError, match=r"suite file '.*default.json' cannot be read"):
        read_suite("default", tmp_path)
    (tmp_path / "angles.json").write_text("__import__('os').system('touch pwned')")
    with pytest.raises(ValueError, match="cannot be read"):
        read_suite("angles", tmp_path)
    assert not Path("pwned").exists()
    with pytest.raises(ValueError, match="first must be a whole number >= 1"):
        read_suite("default", first=0)


def test_pursuer_card_is_the_worst_per_start_over_the_evaders() -> None:
    suite = head("default", 12)
    card = score("pursuer", "analytic", suite)
    assert card["opponents"] == ["plan_aware", "shadow_seeking", "corner_rush", "random"]
    episodes = card["episodes"]
    worst = [min(episodes[e][k].ratio for e in card["opponents"]) for k in range(12)]
    assert card["worst"]["min_ratio"] == pytest.approx(min(worst))
    assert card["worst"]["p5_ratio"] == pytest.approx(np.percentile(worst, 5))
    assert card["worst"]["share_at_least_0_95"] == pytest.approx(np.mean(np.array(worst) >= 0.95))
    # The paper's guarantee: no evader breaks the analytic pursuer's sight before t_f*.
    assert min(worst) >= 1.0 - 1e-9
    # The plan-aware evader makes it tight: within two steps of t_f*.
    for e in episodes["plan_aware"]:
        assert e.outcome == "escaped" and e.tracking_time <= e.tf_star + 2 * 0.05


def test_evader_card_rates_it_against_both_analytic_pursuers() -> None:
    suite = head("speeds", 8)
    card = score("evader", "plan_aware", suite)
    assert set(card["against"]) == {"analytic", "analytic_feedback"}
    open_loop = card["episodes"]["analytic"]
    for start, e in zip(suite.starts, open_loop, strict=True):
        # Each episode is played in its start's own game: its t_f* is the suite's.
        assert e.tf_star == pytest.approx(start.tf_star, rel=1e-12)
        assert e.outcome == "escaped"
        assert 1.0 <= e.ratio <= 1.0 + 2 * start.config.dt / start.tf_star
    summary = card["against"]["analytic"]
    assert summary["escape_rate"] == 1.0
    assert summary["mean_ratio"] == pytest.approx(np.mean([e.ratio for e in open_loop]))


def test_markdown_card_shows_the_cards_numbers() -> None:
    card = score("pursuer", "analytic", head("angles", 5))
    text = markdown(card, "analytic")
    assert text.startswith("### analytic (pursuer) on `angles` v1, 5 starts")
    w = card["worst"]
    row = f"| all | {w['rated']} | {w['min_ratio']:.3f} | {w['p5_ratio']:.3f} |"
    assert row in text
    for word in w["by_word"]:
        assert f"| {word} |" in text


def _no_constants(name: str) -> None:
    raise AssertionError(f"JSON holds {name}")


def test_cli_writes_strict_json_and_the_printed_markdown(tmp_path: Path, capsys) -> None:
    out, md = tmp_path / "card.json", tmp_path / "card.md"
    score_cards.main(
        ["--pursuer", "analytic", "--suite", "default", "speeds", "--first", "3",
         "--json", str(out), "--markdown", str(md)]
    )  # fmt: skip
    printed = capsys.readouterr().out
    cards = json.loads(out.read_text(), parse_constant=_no_constants)
    assert [c["suite"] for c in cards] == ["default", "speeds"]
    assert all(len(c["episodes"]["random"]) == 3 for c in cards)
    assert md.read_text() in printed


def test_a_saved_evader_plays_every_game_of_a_suite(tmp_path: Path) -> None:
    run = train_evader.main(
        ["--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
         "--total-timesteps", "128", "--eval-every", "0", "--no-progress-bar",
         "--runs-dir", str(tmp_path)]
    )  # fmt: skip
    suite = head("angles", 3)
    card = score("evader", str(run.model_path), suite)
    for e, start in zip(card["episodes"]["analytic"], suite.starts, strict=True):
        assert e.tf_star == pytest.approx(start.tf_star, rel=1e-12)
        assert e.ratio is not None and e.ratio >= 1.0 - 1e-9  # the guarantee holds for it too


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--pursuer", "analytic", "--evader", "plan_aware"], "give exactly one of --pursuer"),
        ([], "give exactly one of --pursuer"),
        (["--pursuer", "analytic", "--suite", "hard"], "suite must be one of"),
        (["--evader", "plan_aware", "--opponents", "random"], "opponents are for --pursuer"),
        (["--pursuer", "analytic", "--first", "0"], "first must be a whole number >= 1"),
        (["--evader", "analytic"], "evader must be one of"),
    ],
)
def test_cli_rejects_bad_arguments(argv, message, capsys) -> None:
    with pytest.raises(SystemExit) as err:
        score_cards.main(argv)
    assert err.value.code == 2
    assert message in capsys.readouterr().err
