"""Training learned players against the analytic pursuer and each other (stable-baselines3).

Needs the train extra: `pip install -e ".[train]"` from the clone.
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
