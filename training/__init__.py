"""Training learned players against the analytic pursuer and each other (stable-baselines3).

Needs the train extra: `pip install "corner-tracking[train]"`.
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
