"""Reading and writing the tools' data files safely: JSON of bounded depth, whole files or none.

Every JSON file the tools read (a model's `data`, an exported RLlib module's `.rllib.json`, the
benchmark's suites, a run's `config.json`, a starts file) goes through `parse_json`, so that a
hostile one ends in one line naming the file, never in a RecursionError. Every file they write
that a later run reads (checkpoints, models, reports) goes through `write_atomically`: written to a
temporary file in the same folder, then renamed, so that a full disk or a Ctrl-C leaves the old
file or none, never a truncated one under the real name.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

# Deeper than any file of the project (a model's data nests 4 levels): a bound well below
# Python's recursion limit, so that nothing that walks a value read here can recurse too deep.
MAX_JSON_DEPTH = 32


class WriteError(OSError):
    """A file could not be written (the disk full, the folder gone): its message is one line."""


def parse_json(text: str | bytes, what: str) -> Any:
    """The JSON value of `text`; ValueError in one line, naming `what` (e.g. "suite file
    'x.json'"), where it is no JSON or nests deeper than MAX_JSON_DEPTH."""
    try:
        value = json.loads(text)
    except RecursionError:
        raise ValueError(f"{what} nests deeper than {MAX_JSON_DEPTH} levels: refused") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{what} is not JSON: {err}") from None
    if json_depth(value, MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise ValueError(f"{what} nests deeper than {MAX_JSON_DEPTH} levels: refused")
    return value


def read_json(path: str | Path, what: str) -> Any:
    """`parse_json` of the file at `path` (ValueError, naming `what`, if it cannot be read)."""
    try:
        raw = Path(path).read_bytes()
    except OSError as err:
        raise ValueError(f"{what} cannot be read: {err.strerror or err}") from None
    return parse_json(raw, what)


def json_depth(value: Any, limit: int) -> int:
    """How deep lists and dicts nest in `value` (0 for a number or a string), found without
    recursion; the walk stops at the first level past `limit`."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = list(item.values())
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > limit:
            return deepest
        stack.extend((child, depth + 1) for child in children)
    return deepest


def write_atomically(path: str | Path, write: Callable[[Path], None]) -> None:
    """Make the file `path` with `write(temporary)`, a temporary file in the same folder renamed
    to `path` once complete: where `write` fails (WriteError, one line, for an OSError) or is
    interrupted, `path` stays as it was and the temporary is removed. The temporary ends in
    `path`'s suffix, so that writers that add a missing suffix (SB3's save) write it as named."""
    path = Path(path)
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.partial{path.suffix}")
    try:
        write(temporary)
        with temporary.open("rb") as done:
            os.fsync(done.fileno())  # on the disk before it takes the real name
        os.replace(temporary, path)
    except OSError as err:
        temporary.unlink(missing_ok=True)
        raise WriteError(f"cannot write {str(path)!r}: {err.strerror or err}") from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text_atomically(path: str | Path, text: str) -> None:
    """`text` to the file `path`, whole or not at all (`write_atomically`)."""
    write_atomically(path, lambda temporary: temporary.write_text(text))
