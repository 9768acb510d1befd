"""Build argparse options from frozen config dataclasses.

Each config field becomes ``--field-name``; its help text is the field's docstring
(the string literal right below it in the class body), so configs are documented once.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import re
import sys
import textwrap
import typing
from typing import Any

from modules.errors import UserError


_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$",
                              re.IGNORECASE)
"""What argparse should read as a negative number, not an option: also ``-1e-3``, ``-inf``
(its own pattern only knows ``-1`` and ``-1.5``), so ``--init-low -inf`` reaches the config
check and gets its one-line message."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line on stderr and exit status 2;
    values such as ``-1e-3`` and ``-inf`` are read as numbers, not options."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> typing.NoReturn:  # noqa: D102
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


@functools.lru_cache(maxsize=None)
def field_docs(cls: type) -> dict[str, str]:
    """Map each field of dataclass ``cls`` to the docstring written below it (cached: it
    parses the class source, the bulk of building the parser)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body  # type: ignore[attr-defined]
        for node, nxt in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                    and isinstance(nxt.value.value, str)):
                docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_dataclass_args(parser: argparse.ArgumentParser, cls: type,
                       skip: tuple[str, ...] = ()) -> None:
    """Add one option per field of ``cls`` (defaults shown in ``--help``)."""
    docs = field_docs(cls)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.init:
            continue
        tp = hints[f.name]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        help_ = docs.get(f.name, "")
        kwargs: dict[str, Any] = {"dest": f.name, "default": argparse.SUPPRESS}
        origin = typing.get_origin(tp)
        shown = default
        if tp is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        elif origin is typing.Literal:
            kwargs["choices"] = list(typing.get_args(tp))
            kwargs["type"] = type(typing.get_args(tp)[0])
        elif origin is tuple:
            elem = typing.get_args(tp)[0]
            kwargs["type"] = _comma_list(elem)
            kwargs["metavar"] = "A,B,..."
            shown = ",".join(str(x) for x in default)
        elif tp in (int, float, str):
            kwargs["type"] = tp
        elif tp == typing.Optional[int] or tp == typing.Optional[str]:
            kwargs["type"] = typing.get_args(tp)[0]
        else:
            raise TypeError(f"unsupported config field type {tp!r} for {f.name}")
        parser.add_argument(_option(f.name), help=f"{help_} (default: {shown})", **kwargs)


def _comma_list(elem: type):
    def parse(text: str) -> tuple:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
        try:
            return tuple(elem(t) for t in items)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from exc
    parse.__name__ = f"list of {elem.__name__}"
    return parse


def dataclass_from_args(cls: type, args: argparse.Namespace, **overrides: Any):
    """Build ``cls`` from the options the user gave; the rest keep their defaults.

    ``__post_init__`` validation errors (``ValueError``, naming the field) become
    ``UserError``: the CLI prints them as one line and exits with status 2.
    """
    names = {f.name for f in dataclasses.fields(cls)}
    given = {k: v for k, v in vars(args).items() if k in names}
    given.update(overrides)
    try:
        return cls(**given)
    except ValueError as exc:
        raise UserError(str(exc)) from exc
