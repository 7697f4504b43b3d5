"""A command line from a dataclass: one ``--flag`` per field, parsed back into the dataclass.

The one copy of what the training scripts (cleanrl style: ``@dataclass Args``, a one-line
docstring under each field) need from argparse. A field ``env_id`` becomes ``--env-id``; its
help is ``field(metadata={"help": ...})`` if given, else the string literal under the field::

    @dataclass(frozen=True)
    class Args:
        seed: int = 1
        "seed of torch and numpy"  # (the scripts write it between triple quotes)
        out: Path = field(default=Path("run.pt"), metadata={"help": "where to write"})

    args = parse_dataclass(Args, description="Train the victim")

Field types: ``int``, ``float``, ``str``, ``Path`` (converted by that type), ``bool``
(``--flag`` / ``--no-flag``), ``X | None`` (a value is converted as ``X``; ``None`` is only a
default), ``tuple[X, ...]`` (one or more values) and ``tuple[X, X]`` (exactly that many). A
field without a default is a required flag; a field of any other type is a ``TypeError``
naming it. A bad value is argparse's usual error: usage, the message, exit status 2.

It imports nothing of ``roadside``, so any folder may use it.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import textwrap
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

_SCALARS: dict[Any, Callable[[str], Any]] = {int: int, float: float, str: str, Path: Path}


def field_docs(cls: type) -> dict[str, str]:
    """The string literal written under each field of ``cls`` or of a dataclass it derives
    from (its first paragraph, one line; the class's own doc wins)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__[:-1]):
        docs.update(_own_field_docs(klass))
    return docs


def _own_field_docs(cls: type) -> dict[str, str]:
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):  # no source (defined in a REPL or by exec)
        return {}
    body = next((node.body for node in tree.body if isinstance(node, ast.ClassDef)), [])
    docs = {}
    for node, after in itertools.pairwise(body):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            first = inspect.cleandoc(after.value.value).split("\n\n")[0]
            docs[node.target.id] = " ".join(first.split())
    return docs


def _optional_inner(tp: Any) -> Any:
    """``X`` for ``X | None`` / ``Optional[X]``; ``tp`` itself otherwise."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(rest) == 1:
            return rest[0]
    return tp


def _scalar(name: str, tp: Any) -> Callable[[str], Any]:
    """The converter of one value of field ``name``."""
    if tp in _SCALARS:
        return _SCALARS[tp]
    raise TypeError(
        f"field {name!r} has type {tp!r}: a command-line flag takes int, float, str, Path, bool, "
        f"X | None or tuple[X, ...] of those"
    )


def _argument(f: dataclasses.Field, tp: Any, help_text: str | None) -> tuple[str, dict]:
    """``(flag, add_argument keyword arguments)`` for one field."""
    flag = f"--{f.name.replace('_', '-')}"
    kwargs: dict[str, Any] = {"dest": f.name}
    if f.default is not dataclasses.MISSING:
        kwargs["default"] = f.default
    elif f.default_factory is not dataclasses.MISSING:
        kwargs["default"] = f.default_factory()
    else:
        kwargs["required"] = True
    inner = _optional_inner(tp)
    if inner is bool:
        kwargs["action"] = argparse.BooleanOptionalAction
    elif typing.get_origin(inner) is tuple:
        items = typing.get_args(inner)
        if len(items) == 2 and items[1] is Ellipsis:
            kwargs.update(nargs="+", type=_scalar(f.name, items[0]))
        elif items and len(set(items)) == 1:
            kwargs.update(nargs=len(items), type=_scalar(f.name, items[0]))
        else:
            raise TypeError(
                f"field {f.name!r} has type {tp!r}: a tuple flag takes tuple[X, ...] or "
                f"tuple[X, X, ...] of one type X"
            )
    else:
        kwargs["type"] = _scalar(f.name, inner)
    help_text = (help_text or "").replace("%", "%%")
    if "default" in kwargs:
        help_text = f"{help_text} (default: %(default)s)".strip()
    kwargs["help"] = help_text
    return flag, kwargs


def dataclass_parser(cls: type, **parser_kwargs: Any) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` (built with ``parser_kwargs``) with one flag per field of ``cls``."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"parse_dataclass needs a dataclass type, got {cls!r}")
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    parser = argparse.ArgumentParser(**parser_kwargs)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        flag, kwargs = _argument(f, hints[f.name], f.metadata.get("help", docs.get(f.name)))
        parser.add_argument(flag, **kwargs)
    return parser


def parse_dataclass(cls: type[T], argv: Sequence[str] | None = None, **parser_kwargs: Any) -> T:
    """``cls`` from the command line ``argv`` (default ``sys.argv[1:]``); ``parser_kwargs``
    (``description``, ``formatter_class``, ``prog``, ...) go to ``argparse.ArgumentParser``.

    Flags not given keep the field's default. Tuple fields arrive as tuples."""
    parser = dataclass_parser(cls, **parser_kwargs)
    namespace = vars(parser.parse_args(argv))
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in namespace.items()}
    return cls(**values)


def reject(args: Any, names: Sequence[str], accepted: Callable[[Any], bool], expected: str) -> None:
    """``ValueError`` naming the first field of ``names`` whose value ``accepted`` refuses, as
    its flag: ``--batch-size 0 is not accepted; expected >= 1``. The training scripts' checks."""
    for name in names:
        value = getattr(args, name)
        if not accepted(value):
            raise ValueError(f"--{name.replace('_', '-')} {value} is not accepted; expected {expected}")


def flags_of(args: Any, *, always: Sequence[str] = (), skip: Sequence[str] = ()) -> list[str]:
    """The flags that parse back into ``args`` (a dataclass instance): one per field whose value
    differs from its default, and the ``always`` fields however they are set; ``skip`` fields
    never. A record's command then says how its run differed from the defaults."""
    out: list[str] = []
    for f in dataclasses.fields(args):
        if not f.init or f.name in skip:
            continue
        value = getattr(args, f.name)
        default = (f.default if f.default is not dataclasses.MISSING
                   else f.default_factory() if f.default_factory is not dataclasses.MISSING
                   else dataclasses.MISSING)
        if f.name not in always and value == default:
            continue
        flag = f"--{f.name.replace('_', '-')}"
        if isinstance(value, bool):
            out.append(flag if value else f"--no-{flag[2:]}")
        elif isinstance(value, tuple):
            out += [flag, *map(str, value)]
        elif value is not None:
            out += [flag, str(value)]
    return out
