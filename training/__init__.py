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
- `rllib.env` and `rllib.self_play`: the game as an RLlib env, and training on it;
- the entry points: `train_evader`, `train_pursuer`, `self_play`, `demo`, `figures`.
"""

import sys
from importlib.util import find_spec
from pathlib import Path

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


def _imported_by_a_program_of_the_clone() -> bool:
    """Whether the code importing this package is the top level of a program of the clone itself
    (a benchmark, run as `python -m benchmarks.<name>` or as a file), which says a missing extra
    as it says its other errors; anywhere else the error is raised, for the caller to catch."""
    frame = sys._getframe(2)  # past this function and the package's own top level
    while frame is not None and frame.f_code.co_filename.startswith("<frozen importlib"):
        frame = frame.f_back
    if frame is None or frame.f_globals.get("__name__") != "__main__":
        return False
    program = Path(frame.f_code.co_filename)
    return program.is_file() and Path(__file__).resolve().parents[1] in program.resolve().parents


_missing = [name for name in TRAIN_EXTRA_MODULES if find_spec(name) is None]
if _missing:
    _message = (
        f"training needs {', '.join(_missing)}, from the train extra: from the clone, run "
        '`pip install -e ".[train]"`'
    )
    # `python -m training.<tool>`: Python imports this package while it looks for the tool, with
    # argv[0] "-m" until it has found it. There and in a benchmark that imports training, said as
    # the tools say every error: one line, status 2, where a raise would print a traceback.
    if sys.argv[:1] == ["-m"] or _imported_by_a_program_of_the_clone():
        print(f"error: {_message}", file=sys.stderr)
        raise SystemExit(2)
    raise ModuleNotFoundError(_message)

from training.players.model_players import load_player  # noqa: E402  (after the extra's check)

__all__ += ["load_player"]
