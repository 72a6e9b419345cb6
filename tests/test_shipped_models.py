"""The models shipped in `models/` (issue 11, item 4): each loads through the safe loader and
plays the first starts of its suite exactly as its recorded score card says, so that the README's
rows, printed from those cards, are what the files do."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from training.evaluation.score_cards import read_suite, score
from training.sb3.model_files import model_metadata, read_model_data

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
MODELS = sorted(MODELS_DIR.glob("*.zip"))
FIRST = 10  # starts of each card replayed here (the whole card is `training.benchmark`'s output)
MAX_BYTES = 1_000_000  # a shipped model stays small


def _cards(model: Path) -> list[dict]:
    """The model's score cards, one per suite (`training.benchmark --json`)."""
    return json.loads(model.with_suffix(".card.json").read_text())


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


CARDS = [(model, k) for model in MODELS for k in range(len(_cards(model)))]


@pytest.mark.parametrize(("model", "k"), CARDS, ids=[f"{m.stem}-{k}" for m, k in CARDS])
def test_a_shipped_model_replays_the_first_starts_of_its_card(model: Path, k: int) -> None:
    card = _cards(model)[k]
    again = score(card["role"], str(model), read_suite(card["suite"], first=FIRST))
    assert again["opponents"] == card["opponents"]
    for opponent in card["opponents"]:
        recorded = card["episodes"][opponent][:FIRST]
        played = again["episodes"][opponent]
        assert len(played) == len(recorded) == FIRST
        for old, new in zip(recorded, played, strict=True):
            assert new.outcome == old["outcome"], (opponent, old)
            assert math.isclose(new.tracking_time, old["tracking_time"], abs_tol=1e-9)
