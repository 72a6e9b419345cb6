"""Training learned players against the analytic pursuer and each other (stable-baselines3).

Needs the train extra: `pip install -e ".[train]"` from the clone.

The modules, each importing only those listed before it (`tests/test_layout.py` checks that no
import cycle exists):

- `cli` and `runs`: the scripts' parsing and clear errors, and their run folders;
- `layers.wrappers`, `layers.starts`, `layers.game_randomisation`: the training env's layers
  (heading actions, canonical frame, value shaping; winnable and hard starts; the games drawn
  per episode, domain randomisation);
- `features`: the corner-centred features of the networks (saved models name it at this path);
- `sb3.model_files`: saved stable-baselines3 models, read without unpickling;
- `players`: every player by name, scripted (`registry`) or learned (`model_players`,
  `rllib.players`), for one game and for many;
- `args`: the scripts' arguments (the game and its starts, the learner, the run);
- `layers.vec_envs`: the training envs, every layer stacked over the pymunk env or the engine;
- `evaluation`: episodes measured against the game's value, the score cards, their figures;
- `sb3.imitation` and `sb3.loop`: imitation of a teacher, and training;
- `rllib.self_play`: training on RLlib;
- the entry points: `train_evader`, `train_pursuer`, `self_play`, `demo`, `figures`.
"""

import sys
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
    _message = (
        f"training needs {', '.join(_missing)}, from the train extra: from the clone, run "
        '`pip install -e ".[train]"`'
    )
    if sys.argv[:1] == ["-m"]:
        # `python -m training.<tool>`: Python imports this package while it looks for the tool,
        # with argv[0] "-m" until it has found it. Said as the tools say every error: one line,
        # status 2, where a raise would print a traceback.
        print(f"error: {_message}", file=sys.stderr)
        raise SystemExit(2)
    raise ModuleNotFoundError(_message)

from training.players.model_players import load_player  # noqa: E402  (after the extra's check)

__all__ += ["load_player"]
