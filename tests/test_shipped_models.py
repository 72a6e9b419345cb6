"""The models shipped in `models/`: each loads through the safe loader, its score card is what
`training.evaluation.score_cards` computes from the card's own episodes on its suite's starts, and
the model plays the first starts of the card as the card says, on any CPU, so that the docs'
rows, printed from those cards, are what the files do.

What a card promises across CPUs. The network acts in float32, and another CPU's float32
arithmetic may differ in the last bits (another order of a sum, fused multiply-adds); an episode
whose start lies near one of the policy's decision boundaries may then go another way, another
length or another outcome. So a card promises:

- its aggregates (escape rate, ratios, shares, the pursuer's worst) are the summaries of its
  episodes, and its episodes are played from its suite's starts;
- replayed on any CPU, all but at most one in twenty of its episodes end as recorded (at most
  one of 20 replayed, two of 40): the same outcome and the same tracking time (on the machine
  that made a card, every one does).
  An aggregate of a card replayed elsewhere moves only through the few episodes that differ.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

from training.evaluation.evaluate import EpisodeResult, suite_results, summarize
from training.evaluation.score_cards import read_suite, score
from training.sb3.model_files import model_metadata, read_model_data

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
MODELS = sorted(MODELS_DIR.glob("*.zip"))
FIRST = 10  # starts of each card replayed here (the whole card is the score-card tool's output)
MAX_BYTES = 1_000_000  # a shipped model stays small
# At most one replayed episode in this many may end otherwise than its card says (another CPU's
# last bits of float32 tipping an episode at a decision boundary); any more is a wrong model or
# a wrong card.
DIFFERING_SHARE = 20
# Values the card computed in float64 (the planner's t_f*, ratios, their summaries) agree with
# those recomputed here to the last bits a CPU's libm or summation order may change.
REL_TOL = 1e-12


def _cards(model: Path) -> list[dict[str, Any]]:
    """The model's score cards, one per suite (`training.evaluation.score_cards --json`)."""
    return json.loads(model.with_suffix(".card.json").read_text())


def _episode(record: dict[str, Any]) -> EpisodeResult:
    """An episode of a card (`episode_json`'s record) as the benchmark measured it."""
    return EpisodeResult(
        evader=record["evader"],
        pursuer_start=tuple(record["pursuer_start"]),
        evader_start=tuple(record["evader_start"]),
        outcome=record["outcome"],
        tracking_time=record["tracking_time"],
        tf_star=math.inf if record["tf_star"] is None else record["tf_star"],
        word=record["word"],
        terminal=record["terminal"],
        ratio=record["ratio"],
    )


def _assert_close(recomputed: Any, recorded: Any, where: str) -> None:
    """`recomputed` (a summary) equals the card's `recorded` one: the same keys, integers and
    words exactly, floats to REL_TOL."""
    if isinstance(recomputed, dict):
        assert isinstance(recorded, dict) and recomputed.keys() == recorded.keys(), where
        for key in recomputed:
            _assert_close(recomputed[key], recorded[key], f"{where}.{key}")
    elif isinstance(recomputed, float) and not isinstance(recorded, bool):
        assert isinstance(recorded, int | float), where
        assert math.isclose(recomputed, recorded, rel_tol=REL_TOL), (where, recomputed, recorded)
    else:
        assert recomputed == recorded, (where, recomputed, recorded)


def test_every_shipped_model_has_its_card_and_training_record() -> None:
    assert MODELS, "models/ ships no model"
    for model in MODELS:
        assert model.stat().st_size < MAX_BYTES, model
        record = json.loads(model.with_suffix(".json").read_text())
        meta = model_metadata(read_model_data(model))
        assert record["command"].startswith("python -m training."), model
        assert [card["suite"] for card in _cards(model)] == record["suites"], model
        for card in _cards(model):
            assert meta["role"] == card["role"] == record["role"], model
            assert card["player"] == f"models/{model.name}", model


def test_a_training_record_names_modules_that_exist_and_no_duration() -> None:
    """The record's commands start modules of today's tree and the modules its method names are
    there: a user copies them. It says when and on what a model was trained, not how long that
    took, which depends on the machine and its load."""
    for model in MODELS:
        record = json.loads(model.with_suffix(".json").read_text())
        started = re.findall(r"python -m ([\w.]+)", f"{record['command']} {record['score']}")
        named = re.findall(r"\btraining(?:\.\w+)+", record["method"])
        assert started and record["score"].startswith("python -m "), model
        for module in [*started, *named]:
            assert importlib.util.find_spec(module) is not None, (model, module)
        assert not re.search(r"\d\s*(s|min|minutes?|hours?)\b", record["trained"]), model


CARDS = [(model, k) for model in MODELS for k in range(len(_cards(model)))]
CARD_IDS = [f"{m.stem}-{k}" for m, k in CARDS]


@pytest.mark.parametrize(("model", "k"), CARDS, ids=CARD_IDS)
def test_a_shipped_card_is_the_summary_of_its_episodes_on_its_suite(model: Path, k: int) -> None:
    card = _cards(model)[k]
    suite = read_suite(card["suite"])
    assert (card["version"], card["starts"]) == (suite.version, len(suite.starts))
    horizon = max(s.config.horizon for s in suite.starts)
    per_opponent = {}
    for opponent in card["opponents"]:
        records = card["episodes"][opponent]
        assert len(records) == len(suite.starts), opponent
        episodes = [_episode(r) for r in records]
        for start, episode in zip(suite.starts, episodes, strict=True):
            where = (opponent, episode)
            assert (episode.pursuer_start, episode.evader_start) == (start.pursuer, start.evader)
            assert math.isclose(episode.tf_star, start.tf_star, rel_tol=REL_TOL), where
            assert (episode.word, episode.terminal) == (start.word, start.terminal), where
            # A whole number of steps, or the horizon for an episode the evader did not escape.
            limit = start.config.horizon
            steps = episode.tracking_time / start.config.dt
            assert math.isclose(steps, round(steps), abs_tol=1e-9), where
            assert episode.tracking_time <= limit, where
            assert episode.outcome == "escaped" or episode.tracking_time == limit, where
            if 0.0 < episode.tf_star < limit:
                ratio = episode.tracking_time / episode.tf_star
                assert math.isclose(episode.ratio, ratio, rel_tol=REL_TOL), where
            else:
                assert episode.ratio is None, where
        _assert_close(summarize(episodes, horizon), card["against"][opponent], opponent)
        per_opponent[opponent] = episodes
    if card["role"] == "pursuer":
        _assert_close(summarize(suite_results(per_opponent), horizon), card["worst"], "worst")
    else:
        assert "worst" not in card


@pytest.mark.parametrize(("model", "k"), CARDS, ids=CARD_IDS)
def test_a_shipped_model_replays_the_first_starts_of_its_card(model: Path, k: int) -> None:
    card = _cards(model)[k]
    again = score(card["role"], str(model), read_suite(card["suite"], first=FIRST))
    assert again["opponents"] == card["opponents"]
    pairs = []
    for opponent in card["opponents"]:
        recorded = card["episodes"][opponent][:FIRST]
        played = again["episodes"][opponent]
        assert len(played) == len(recorded) == FIRST
        pairs += [(opponent, _episode(old), new) for old, new in zip(recorded, played, strict=True)]
    for _, old, new in pairs:
        assert (new.pursuer_start, new.evader_start) == (old.pursuer_start, old.evader_start)
    differing = [
        (opponent, old.evader_start, old.outcome, old.tracking_time, new.outcome, new.tracking_time)
        for opponent, old, new in pairs
        if new.outcome != old.outcome
        or not math.isclose(new.tracking_time, old.tracking_time, abs_tol=1e-9)
    ]
    allowed = len(pairs) // DIFFERING_SHARE
    assert len(differing) <= allowed, (
        f"{len(differing)} of {len(pairs)} episodes end otherwise than the card says, where a"
        f" CPU's last bits may tip at most {allowed}: (opponent, evader start, recorded outcome"
        f" and time, replayed ones) {differing}"
    )
