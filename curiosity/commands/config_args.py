"""Command-line flags generated from a configuration dataclass: the config is the interface.

Every field of the dataclass becomes one flag named after it (``learning_rate`` ->
``--learning-rate``): the type from its annotation (``int``, ``float``, ``str``, ``bool`` as
``--x/--no-x``, ``X | None``), the choices from a ``Literal[...]`` annotation, the help text
from the field's entry in the class docstring's ``Attributes:`` section, and the default shown
in the help. A flag that is not given is left out of the parsed namespace (``argparse.SUPPRESS``),
so :func:`config_kwargs` returns only what the user set and the dataclass's own defaults, or a
stored config's values on resume, fill in the rest. Older spellings stay as aliases.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Literal, get_args, get_origin, get_type_hints


def attribute_docs(cls: type) -> dict[str, str]:
    """Each field's documentation, one line each: the string literal right after the field in
    the class body, or else its entry in the class docstring's ``Attributes:`` section."""
    docs = _section_docs(cls)
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):
        return docs
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node, after in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def _section_docs(cls: type) -> dict[str, str]:
    doc = cls.__doc__ or ""
    match = re.search(r"^\s*Attributes:\s*$", doc, flags=re.M)
    if not match:
        return {}
    docs: dict[str, str] = {}
    current: str | None = None
    indent: int | None = None
    for line in doc[match.end() :].splitlines():
        if not line.strip():
            continue
        width = len(line) - len(line.lstrip())
        entry = re.match(r"\s*(\w+): (.*)", line)
        if entry and (indent is None or width == indent):
            indent = width
            current = entry.group(1)
            docs[current] = entry.group(2).strip()
        elif current is not None and indent is not None and width > indent:
            docs[current] += " " + line.strip()
        else:
            break
    return docs


def _plain(text: str) -> str:
    """Docstring markup made readable in ``--help`` (``code`` -> code, %-signs escaped)."""
    return re.sub(r"``([^`]*)``", r"\1", re.sub(r":\w+:`~?([^`]*)`", r"\1", text)).replace(
        "%", "%%"
    )


def _kind(hint: Any) -> tuple[Any, bool, tuple[Any, ...] | None]:
    """(base type, optional, choices) of an annotation."""
    optional = False
    origin = get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(hint) if a is not type(None)]
        optional = len(args) < len(get_args(hint))
        hint = args[0] if len(args) == 1 else str
        origin = get_origin(hint)
    if origin is Literal:
        choices = get_args(hint)
        return type(choices[0]), optional, choices
    return hint, optional, None


def add_config_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls: type,
    *,
    aliases: Mapping[str, Iterable[str]] | None = None,
    types_: dict[str, Callable[[str], Any]] | None = None,
    help_: dict[str, str] | None = None,
    skip: Iterable[str] = (),
    argparse_kwargs: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[str]:
    """Add one flag per field of the dataclass ``cls``.

    Args:
        parser: Where the flags go.
        cls: The configuration dataclass.
        aliases: Field -> other flag spellings (kept for older command lines).
        types_: Field -> argparse ``type`` callable replacing the annotation's (e.g.
            ``positive_int``).
        help_: Field -> help text replacing the docstring's.
        skip: Fields without a flag.
        argparse_kwargs: Field -> ``add_argument`` keyword arguments replacing the generated
            ones (a ``metavar``, a whole ``help``, ``action="store_true"`` without a ``--no-``
            form, a ``type`` used as is: an optional field's flag then takes no ``none``).

    Returns:
        The fields that got a flag.
    """
    hints = get_type_hints(cls)
    docs = attribute_docs(cls)
    aliases, types_, help_ = aliases or {}, types_ or {}, help_ or {}
    added = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        names = ["--" + f.name.replace("_", "-"), *aliases.get(f.name, ())]
        base, optional, choices = _kind(hints[f.name])
        default = f.default if f.default is not dataclasses.MISSING else None
        text = _plain(help_.get(f.name, docs.get(f.name, "")))
        shown = "none" if default is None else default
        kwargs: dict[str, Any] = {
            "dest": f.name,
            "default": argparse.SUPPRESS,
            "help": f"{text} (default {shown})".strip(),
        }
        if base is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            convert = types_.get(f.name, base if base in (int, float, str) else str)
            if optional:
                kwargs["type"] = _or_none(convert)
                kwargs["metavar"] = f.name.upper()
            else:
                kwargs["type"] = convert
            if choices is not None:
                kwargs["choices"] = list(choices) + ([None] if optional else [])
                kwargs["metavar"] = "{" + ",".join(map(str, choices)) + "}"
        kwargs.update((argparse_kwargs or {}).get(f.name, {}))
        parser.add_argument(*names, **kwargs)
        added.append(f.name)
    return added


def _or_none(convert: Callable[[str], Any]) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        return None if text.lower() in ("none", "null") else convert(text)

    parse.__name__ = getattr(convert, "__name__", "value")
    return parse


def config_kwargs(cls: type, namespace: argparse.Namespace) -> dict[str, Any]:
    """The fields of ``cls`` that were given on the command line."""
    given = vars(namespace)
    return {f.name: given[f.name] for f in dataclasses.fields(cls) if f.name in given}
