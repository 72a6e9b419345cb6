"""What a player spec names: a scripted player, a saved SB3 model or an exported RLlib module."""

from __future__ import annotations

RLLIB_SUFFIX = ".rllib.json"  # an exported RLlib module's spec (`training.rllib.players`)


def is_model_spec(spec: str) -> bool:
    """Whether `spec` names a saved model (a path ending in .zip) rather than a scripted player."""
    return spec.endswith(".zip")


def is_rllib_spec(spec: str) -> bool:
    """Whether `spec` names an exported RLlib module (a path ending in .rllib.json)."""
    return spec.endswith(RLLIB_SUFFIX)
