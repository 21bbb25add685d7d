"""Command-line flags generated from a config dataclass: each default is written once, in the dataclass.

>>> add_config_flags(parser, TrainConfig, skip={"agent"})       # doctest: +SKIP
>>> TrainConfig(**config_values(args, TrainConfig))               # doctest: +SKIP

Every field becomes ``--field-name`` (``dest`` the field's name) with the field's type (a
``bool`` one ``--field-name`` / ``--no-field-name``), and
its help is the field's docstring (the string literal under it in the class body, read with
``ast``) followed by the dataclass default. The flags default to ``None``, so
:func:`config_values` passes on only what was given and the dataclass fills in the rest.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Collection, Mapping, Sequence
from typing import Any

_SCALARS = (int, float, str, bool)


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """The docstring of each field of the dataclass ``cls``, by field name (fields without one are left out)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, after in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def _plain(doc: str) -> str:
    """A docstring as one line of help text: ``code`` and :role:`x` marks dropped, ``%`` escaped."""
    text = " ".join(doc.split())
    text = re.sub(r":\w+:`~?([^`]+)`", lambda m: m.group(1).rsplit(".", 1)[-1], text)
    return text.replace("``", "").replace("%", "%%")


def _scalar_type(hint: Any) -> type | None:
    """``int``, ``float``, ``str`` or ``bool`` for a field of that type or that type ``| None``; else None."""
    if hint in _SCALARS:
        return hint
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and args[0] in _SCALARS:
            return args[0]
    return None


def flag_fields(cls: type, skip: Collection[str] = ()) -> list[dataclasses.Field]:
    """The fields of ``cls`` that :func:`add_config_flags` turns into flags: scalar ones, not in ``skip``."""
    hints = typing.get_type_hints(cls)
    return [f for f in dataclasses.fields(cls) if f.name not in skip and _scalar_type(hints[f.name]) is not None]


def add_config_flags(
    parser: argparse.ArgumentParser,
    cls: type,
    *,
    skip: Collection[str] = (),
    flags: Mapping[str, Sequence[str]] | None = None,
    choices: Mapping[str, Sequence[Any]] | None = None,
    helps: Mapping[str, str] | None = None,
) -> None:
    """Add one flag per scalar field of the dataclass ``cls`` (see the module docstring).

    ``flags`` renames a field's flag(s) (``{"warmup_samples": ["--warmup"]}``), ``choices``
    restricts its values, ``helps`` replaces its docstring as help; the default is still
    appended. A ``bool`` field gets ``--name`` and ``--no-name``. Fields in ``skip`` and fields
    that are not ``int``/``float``/``str``/``bool`` get no flag.
    """
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    flags, choices, helps = flags or {}, choices or {}, helps or {}
    for f in flag_fields(cls, skip):
        names = flags.get(f.name) or ["--" + f.name.replace("_", "-")]
        text = _plain(helps.get(f.name) or docs.get(f.name, ""))
        if f.default not in (dataclasses.MISSING, None):  # a None default is the docstring's to explain
            text = f"{text} (default: {f.default})" if text else f"default: {f.default}"
        kind = _scalar_type(hints[f.name])
        kwargs: dict[str, Any] = {"dest": f.name, "default": None, "help": text}
        if kind is bool:  # --field-name / --no-field-name
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            kwargs["type"] = kind
        if f.name in choices:
            kwargs["choices"] = tuple(choices[f.name])
        parser.add_argument(*names, **kwargs)


def config_values(args: argparse.Namespace, cls: type, skip: Collection[str] = ()) -> dict[str, Any]:
    """The fields of ``cls`` given on the command line (flags added by :func:`add_config_flags`)."""
    return {f.name: getattr(args, f.name) for f in flag_fields(cls, skip) if getattr(args, f.name, None) is not None}
