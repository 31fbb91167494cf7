"""Argument types shared by the subcommands (argparse ``type=`` callables)."""

from __future__ import annotations

import argparse


def positive_int(text: str) -> int:
    """A strictly positive integer, or an argparse error naming the value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def positive_float(text: str) -> float:
    """A strictly positive number, or an argparse error naming the value as given."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def check_device(name: str | None) -> None:
    """Refuse a CUDA device where none is visible, in one line (before any work).

    Raises:
        ValueError: ``cuda`` or ``cuda:N`` without a usable GPU (see ``resolve_device``).
    """
    if name is not None and name.startswith("cuda"):
        from curiosity.training.parts import resolve_device

        resolve_device(name)
