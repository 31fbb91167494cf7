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
    metavars: Mapping[str, str] | None = None,
    positional: Iterable[str] = (),
    required: Iterable[str] = (),
    repeatable: Iterable[str] = (),
    switches: Iterable[str] = (),
    accept_none: bool = True,
    argparse_kwargs: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[str]:
    """Add one flag per field of the dataclass ``cls``.

    Args:
        parser: Where the flags go.
        cls: The configuration dataclass.
        aliases: Field -> other flag spellings (kept for older command lines).
        types_: Field -> argparse ``type`` replacing the annotation's (e.g. ``positive_int``).
        help_: Field -> help text replacing the docstring's.
        skip: Fields without a flag.
        metavars: Field -> the name its value is shown as in the usage and help.
        positional, required: Fields given by position; fields whose flag must be given.
        repeatable: Fields (``tuple[X, ...]``) whose flag may be repeated, each value kept.
        switches: Boolean fields with one flag that flips the default (``--x`` or ``--no-x``).
        accept_none: Whether an optional field's flag also takes ``none`` (to unset a value).
        argparse_kwargs: Field -> ``add_argument`` keyword arguments over the generated ones.

    Returns:
        The fields that got a flag.
    """
    hints, docs = get_type_hints(cls), attribute_docs(cls)
    aliases, types_, help_ = aliases or {}, types_ or {}, help_ or {}
    overrides = _overrides(metavars or {}, argparse_kwargs or {})
    positional, required, skip = set(positional), set(required), set(skip)
    added = []
    for f in [f for f in dataclasses.fields(cls) if f.name not in skip]:
        flag = _Flag(
            f,
            hints[f.name],
            _plain(help_.get(f.name, docs.get(f.name, ""))),
            types_.get(f.name),
            repeat=f.name in repeatable,
            switch=f.name in switches,
            required=f.name in required or f.name in positional,
            accept_none=accept_none,
        )
        kwargs = flag.kwargs() | overrides.get(f.name, {})
        if f.name in positional:
            del kwargs["dest"], kwargs["default"], kwargs["required"]
            parser.add_argument(f.name, **kwargs)
        else:
            parser.add_argument(*flag.names(), *aliases.get(f.name, ()), **kwargs)
        added.append(f.name)
    return added


@dataclasses.dataclass(frozen=True)
class _Flag:
    """The argparse arguments of one field."""

    field: dataclasses.Field[Any]
    hint: Any
    text: str
    convert: Callable[[str], Any] | None
    repeat: bool
    switch: bool
    required: bool
    accept_none: bool

    @property
    def default(self) -> Any:
        return self.field.default if self.field.default is not dataclasses.MISSING else None

    def names(self) -> list[str]:
        """The flag's spelling: after the field, ``--no-`` first for a switch off."""
        flag = self.field.name.replace("_", "-")
        return ["--no-" + flag if self.switch and self.default else "--" + flag]

    def help(self) -> str:
        """The documentation, and the default where the flag has one to show."""
        if self.required or self.switch or self.repeat:
            return self.text
        shown = "none" if self.default is None else self.default
        return f"{self.text} (default {shown})".strip()

    def kwargs(self) -> dict[str, Any]:
        """``add_argument``'s keyword arguments (the flag's names aside)."""
        kwargs: dict[str, Any] = {
            "dest": self.field.name,
            "default": argparse.SUPPRESS,
            "help": self.help(),
        }
        if self.required:
            kwargs["required"] = True  # and no default is shown
        base, optional, choices = _kind(self.hint)
        if base is bool:
            switch = "store_false" if self.default else "store_true"
            kwargs["action"] = switch if self.switch else argparse.BooleanOptionalAction
            return kwargs
        if self.repeat:
            kwargs["action"] = "append"
            base = get_args(base)[0] if get_origin(base) is tuple else base
        convert = self.convert or (base if base in (int, float, str) else str)
        if optional and self.accept_none:
            kwargs["type"] = _or_none(convert)
            kwargs["metavar"] = self.field.name.upper()
        else:
            kwargs["type"] = convert
        if choices is not None:
            none = [None] if optional and self.accept_none else []
            kwargs["choices"] = list(choices) + none
            kwargs["metavar"] = "{" + ",".join(map(str, choices)) + "}"
        return kwargs


def _overrides(
    metavars: Mapping[str, str], argparse_kwargs: Mapping[str, Mapping[str, Any]]
) -> dict[str, dict[str, Any]]:
    """Field -> the ``add_argument`` keyword arguments given over the generated ones."""
    overrides: dict[str, dict[str, Any]] = {name: {"metavar": m} for name, m in metavars.items()}
    for name, given in argparse_kwargs.items():
        overrides[name] = overrides.get(name, {}) | dict(given)
    return overrides


def _or_none(convert: Callable[[str], Any]) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        return None if text.lower() in ("none", "null") else convert(text)

    parse.__name__ = getattr(convert, "__name__", "value")
    return parse


def config_kwargs(cls: type, namespace: argparse.Namespace) -> dict[str, Any]:
    """The fields of ``cls`` that were given on the command line (a repeated flag's values
    as the field's tuple)."""
    given = vars(namespace)
    hints = get_type_hints(cls)
    kwargs = {f.name: given[f.name] for f in dataclasses.fields(cls) if f.name in given}
    for name, value in kwargs.items():
        if isinstance(value, list) and get_origin(hints[name]) is tuple:
            kwargs[name] = tuple(value)
    return kwargs
