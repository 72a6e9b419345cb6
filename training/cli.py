"""Command-line plumbing the scripts share: tyro parsing and clear errors for bad arguments."""

from __future__ import annotations

import contextlib
import inspect
import io
import os
import re
import sys
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn, TypeVar

import tyro

T = TypeVar("T")
ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
BOX_EDGES = "│╭╮╰╯┃┏┓┗┛"
BOX_TOPS, BOX_BOTTOMS, BOX_RULES = "╭┏", "╰┗", "─━-"


def fail(message: str) -> NoReturn:
    """Exit with status 2 and `message` on stderr, as argparse does for bad arguments."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def program_name(cls: Callable[..., object]) -> str:
    """How the user started the script that defines `cls`, for the usage line: `python -m
    training.train_evader` rather than the absolute path of the file that argv[0] holds."""
    module = cls.__module__
    if module == "__main__":  # run with `python -m`: the module's real name is on its spec
        spec = getattr(sys.modules["__main__"], "__spec__", None)
        if spec is None:  # run as a file: `python training/train_evader.py`
            return f"python {Path(sys.argv[0]).name}"
        module = spec.name
    return f"python -m {module}"


def help_description(docstring: str) -> str:
    """`docstring` laid out for `--help` as it is in the source, wrapped lines and examples kept.

    tyro joins every line with the one before unless it starts with something other than a
    letter (so that wrapped field docstrings flow), which runs an example's continuation lines
    and a docstring's paragraphs together; indenting every line keeps them as written."""
    return textwrap.indent(inspect.cleandoc(docstring), "  ")


def boxed_message(text: str) -> str:
    """The message of an error tyro drew as a box on one line: the message's lines joined, the
    box, its title, the colours and the help after the message's rule left out; "" for none.

    tyro draws the box in UTF-8 (the title in its top border) where stdout's encoding is
    utf-8, else in ASCII (a title line over a rule of dashes)."""
    lines = [line.strip() for line in ANSI_ESCAPE.sub("", text).splitlines() if line.strip()]
    if lines and lines[0][:1] in BOX_TOPS:
        lines = lines[1:]
    elif len(lines) > 1 and _is_rule(lines[1]):
        lines = lines[2:]
    words: list[str] = []
    for line in lines:
        if _is_rule(line) or line[:1] in BOX_BOTTOMS:  # the message is over
            break
        words.extend(line.strip(BOX_EDGES).split())
    message = " ".join(words).removeprefix("Error parsing ")
    # "Unrecognized options: ..." as the tools' own errors read: "unrecognized options: ...".
    return message[:1].lower() + message[1:] if message[1:2].islower() else message


def _is_rule(line: str) -> bool:
    inner = line.strip(BOX_EDGES).strip()
    return bool(inner) and set(inner) <= set(BOX_RULES)


def _dedent_field_docstrings() -> None:
    """Make tyro dedent a field's docstring before it joins the docstring's lines.

    tyro (1.0) joins the lines of a field's docstring first and dedents them after, and it keeps
    a line break before every line that starts with something other than a letter, so the
    indentation of each continuation line broke the help mid-sentence. Its docstrings come from
    `tyro._docstrings.parse_docstring_from_object`; this wraps that function once so that what
    it returns is dedented as `inspect.cleandoc` does (tests/test_commands.py checks the help)."""
    from tyro import _docstrings

    # A tyro that reads docstrings some other way is left as it is.
    parse_docstrings = getattr(_docstrings, "parse_docstring_from_object", None)
    if parse_docstrings is None or getattr(parse_docstrings, "dedents", False):
        return

    def dedented(obj: object) -> dict[str, str]:
        return {name: inspect.cleandoc(text) for name, text in parse_docstrings(obj).items()}

    dedented.dedents = True  # type: ignore[attr-defined]
    _docstrings.parse_docstring_from_object = dedented


def parse(cls: Callable[..., T], argv: Sequence[str] | None, description: str | None) -> T:
    """The dataclass `cls` from the command line (`--help` lists every field's docstring), then
    its `validate()`; a ValueError there exits with status 2 and the message."""
    # Headless: players and envs may import pygame; no window is ever needed here.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    _dedent_field_docstrings()
    captured = io.StringIO()
    try:
        # tyro draws its errors in a box on stderr: caught here, to say them as every other
        # error of the tools is said, one `error:` line.
        with contextlib.redirect_stderr(captured):
            args = tyro.cli(
                cls,
                args=argv,
                prog=program_name(cls),
                description=None if description is None else help_description(description),
            )
    except SystemExit as exit:
        if exit.code not in (0, None):
            fail(boxed_message(captured.getvalue()) or "bad arguments: see --help")
        sys.stderr.write(captured.getvalue())
        raise
    except BrokenPipeError:
        # `--help | head -1`: the reader has gone, so the help ends there, silently and with
        # status 0 as argparse's tools end; stdout to the null device, or the interpreter's last
        # flush of what is left in its buffer would raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise SystemExit(0) from None
    sys.stderr.write(captured.getvalue())
    try:
        args.validate()
    except ValueError as err:
        fail(str(err))
    return args
