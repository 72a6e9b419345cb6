"""The learning algorithms by name, and named presets of their hyperparameters.

`ALGORITHMS` holds what the project needs to know of each stable-baselines3 algorithm: its class,
the `AlgoArgs` fields its constructor takes besides the shared ones, whether it learns from a
replay buffer (off policy: a rollout is one step of every env), where SB3 keeps its policy (how a
saved model without the project's metadata is recognised) and whether imitation can fit its
policy. A new algorithm is one entry here (and its hyperparameters' fields in `AlgoArgs`, if it
has new ones).

`PRESETS` are named sets of hyperparameters, data in `hyperparameters.json` beside this module
(as rl-zoo3's hyperparameter files are): `--preset NAME` of the training scripts starts from one,
and every option given on the command line overrides it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal


@dataclass(frozen=True)
class AlgorithmEntry:
    """One learning algorithm of stable-baselines3, as the project uses it."""

    class_name: str
    """Its class in `stable_baselines3`."""
    arguments: tuple[str, ...]
    """The `AlgoArgs` fields its constructor takes besides those every algorithm takes."""
    off_policy: bool
    """Whether it learns from a replay buffer (a rollout is then one step of every env, and a
    resumed model starts with an empty buffer: saved buffers are pickles, never loaded)."""
    policy_modules: tuple[str, ...]
    """Prefixes of the modules SB3 keeps its policies in, by which a saved model that lacks the
    project's metadata is recognised."""
    imitable: bool
    """Whether `training.sb3.imitation` can fit its policy (a Gaussian's mean, PPO's)."""

    def sb3_class(self) -> type:
        """The stable-baselines3 class."""
        import stable_baselines3  # lazily: it imports torch, which --help never needs

        cls: type = getattr(stable_baselines3, self.class_name)
        return cls


ALGORITHMS: dict[str, AlgorithmEntry] = {
    "ppo": AlgorithmEntry(
        "PPO",
        ("n_steps", "n_epochs", "ent_coef"),
        off_policy=False,
        policy_modules=("stable_baselines3.common", "stable_baselines3.ppo."),
        imitable=True,
    ),
    "sac": AlgorithmEntry(
        "SAC",
        ("buffer_size", "learning_starts"),
        off_policy=True,
        policy_modules=("stable_baselines3.sac.",),
        imitable=False,
    ),
}
# The command line's choices: the registry's names.
AlgorithmName = Literal[tuple(ALGORITHMS)]  # type: ignore[valid-type]

PRESETS_FILE = Path(__file__).resolve().parent / "hyperparameters.json"
PRESETS: dict[str, dict[str, Any]] = {
    name: {key: value for key, value in preset.items() if key != "description"}
    for name, preset in json.loads(PRESETS_FILE.read_text()).items()
}
PresetName = Literal[tuple(PRESETS)]  # type: ignore[valid-type]


def algorithm_entry(name: str) -> AlgorithmEntry:
    """The registry's entry of the algorithm `name` (ValueError naming the algorithms)."""
    if name not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


def algorithm_of(model: Any) -> str:
    """The registry's name of the algorithm that `model` (a stable-baselines3 model) is."""
    for name, entry in ALGORITHMS.items():
        if isinstance(model, entry.sb3_class()):
            return name
    raise ValueError(f"model must be one of {sorted(ALGORITHMS)}, got a {type(model)}")


def algorithm_of_policy(module: str) -> str | None:
    """The name of the algorithm whose policies live in `module`, or None."""
    for name, entry in ALGORITHMS.items():
        if module.startswith(entry.policy_modules):
            return name
    return None


def preset(name: str) -> dict[str, Any]:
    """The hyperparameters of the preset `name` (ValueError naming the presets)."""
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    return dict(PRESETS[name])
