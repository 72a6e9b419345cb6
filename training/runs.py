"""Run folders: one per run, with its config; the run's seed set once."""

from __future__ import annotations

import json
import os
import re
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from training.files import write_text_atomically


def seed_everything(seed: int) -> None:
    """Seed Python's `random`, numpy's global generator and torch, once, at a run's start."""
    from stable_baselines3.common.utils import set_random_seed  # lazily: it loads torch

    set_random_seed(seed)


def check_experiment(experiment: str) -> str:
    """`experiment` itself, or ValueError unless it can name a folder portably."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", experiment):
        raise ValueError(
            f"experiment must be letters, digits, '_', '.' or '-' (it names a folder), "
            f"got {experiment!r}"
        )
    return experiment


def check_creatable_dir(path: str | Path, name: str) -> None:
    """ValueError (naming the argument `name`) unless `path` is a folder one can write in, or
    could be made one; checked without making anything, so that a refused run writes nothing."""
    path = Path(path)
    nearest = path
    while not nearest.exists() and nearest != nearest.parent:
        nearest = nearest.parent
    if not nearest.is_dir():
        raise ValueError(f"{name}: cannot create {str(path)!r}: {str(nearest)!r} is not a folder")
    if not os.access(nearest, os.W_OK | os.X_OK):
        raise ValueError(f"{name}: cannot create {str(path)!r}: {str(nearest)!r} is not writable")


def check_output_file(path: str | Path, name: str) -> None:
    """ValueError (naming the argument `name`) unless a file can be written at `path`: no
    folder, not a file one may not write, in a folder that is there or could be made (checked
    without making anything, so that a tool refuses it before its work, not after)."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{name}: {str(path)!r} is a folder, not a file to write")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{name}: {str(path)!r} is not writable")
    check_creatable_dir(path.parent, name)


def new_run_dir(root: str | Path, experiment: str, seed: int) -> Path:
    """A fresh `root/<experiment>__<seed>__<UTC timestamp>/`; never one that exists already."""
    check_experiment(experiment)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    base = Path(root) / f"{experiment}__{seed}__{stamp}"
    candidate, k = base, 1
    while True:
        try:
            candidate.mkdir(parents=True, exist_ok=False)
            return candidate
        except FileExistsError:
            candidate = base.with_name(f"{base.name}-{k}")
            k += 1


def save_config(run_dir: Path, args: Any, **extra: Any) -> Path:
    """Write the run's arguments (a dataclass) and `extra` facts to `run_dir/config.json`."""
    record = {"args": asdict(args), **extra}
    path = run_dir / "config.json"
    write_text_atomically(path, json.dumps(record, indent=1, default=str))
    return path
