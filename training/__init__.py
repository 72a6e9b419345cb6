"""Training learned players against the analytic pursuer and each other (stable-baselines3).

Needs the train extra: `pip install "corner-tracking[train]"`.

The entry points are the modules at this level (`train_evader`, `train_pursuer`, `self_play`,
`demo`, `figures`), with `args` (their arguments) and `cli` (their parsing); what they build on
lies below, each folder importing only those above it in this list:

- `layers`: the training env's layers (heading actions, canonical frame, value shaping, winnable
  and hard starts, the games drawn per episode);
- `features`: the corner-centred features of the networks (saved models name it at this path);
- `sb3`: stable-baselines3 models read without unpickling, the training loop and imitation;
- `players`: every player by name, scripted or learned, for one game and for many;
- `rllib`: RLlib's exported modules as players and its self-play training;
- `evaluation`: episodes measured against the game's value, the score cards, their figures.
"""

from importlib.util import find_spec

from corner_env import __version__

__all__ = ["__version__"]

# The import names of pyproject.toml's train extra. Checked here, once for every script, so that
# a core-only install says which extra is missing instead of failing on the first import.
TRAIN_EXTRA_MODULES = (
    "matplotlib",
    "pygame",
    "rich",
    "stable_baselines3",
    "tensorboard",
    "torch",
    "tqdm",
    "tyro",
)
_missing = [name for name in TRAIN_EXTRA_MODULES if find_spec(name) is None]
if _missing:
    raise ModuleNotFoundError(
        f"training needs {', '.join(_missing)}, from the train extra: "
        'run `pip install "corner-tracking[train]"`'
    )
