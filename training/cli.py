"""Command-line plumbing the scripts share: tyro parsing and clear errors for bad arguments."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from typing import TypeVar

import tyro

T = TypeVar("T")


def fail(message: str) -> None:
    """Exit with status 2 and `message` on stderr, as argparse does for bad arguments."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def parse(cls: Callable[..., T], argv: Sequence[str] | None, description: str | None) -> T:
    """The dataclass `cls` from the command line (`--help` lists every field's docstring), then
    its `validate()`; a ValueError there exits with status 2 and the message."""
    # Headless: players and envs may import pygame; no window is ever needed here.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    args = tyro.cli(cls, args=argv, description=description)
    try:
        args.validate()
    except ValueError as err:
        fail(str(err))
    return args
