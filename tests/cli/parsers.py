"""What the flag tests share: one ``ane`` subcommand's parser and its actions by destination."""

from __future__ import annotations

import argparse

from curiosity.cli import build_parser


def subparser(name: str) -> argparse.ArgumentParser:
    """The parser of ``ane NAME``, as ``ane`` builds it (plugins included)."""
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def flags(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """A parser's actions by destination."""
    return {a.dest: a for a in parser._actions}
