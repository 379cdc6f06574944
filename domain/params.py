"""Parameter sets declared once: frozen pydantic dataclasses whose fields carry their default,
their help (``description``) and their bounds (``ge``/``gt``/``le``/``lt``).

The API's schemas, the CLI's options and construction read that one declaration;
:func:`explain` says what pydantic refused as a person reads it (``epsilon must be in
[0, 1], got 2``), and constructing a set with a value it refuses raises
:class:`InvalidParams` with that message.
"""

from __future__ import annotations

import functools
import types
import typing
from collections.abc import Mapping
from typing import Annotated, Any, Literal, TypeVar, get_args, get_origin

import pydantic
from pydantic import ConfigDict, ValidationError
from pydantic.fields import FieldInfo

from domain.errors import Invalid

BOUNDS = ("ge", "gt", "le", "lt")
#: pydantic's error types of a value of the right type out of its bounds
_BOUND_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}
#: how many items a short tuple has, in words
_COUNT = {2: "two", 3: "three", 4: "four"}

T = TypeVar("T")


class InvalidParams(Invalid, ValueError):
    """A parameter set given a value its declaration refuses; a ValueError too, as the checks
    by hand before it were (callers and tests catch that)."""


class Must:
    """What a field's value must be, said in words where its type and bounds alone say it less
    clearly: ``Annotated[float, Must("a fraction in {interval}")]``. ``{interval}``, ``{low}``
    and ``{high}`` are the field's declared bounds."""

    def __init__(self, phrase: str) -> None:
        self.phrase = phrase


def params(cls: type[T]) -> type[T]:
    """``cls`` as a frozen pydantic dataclass whose construction (and ``dataclasses.replace``)
    raises :class:`InvalidParams` naming each refused field."""
    cls = pydantic.dataclasses.dataclass(frozen=True, config=ConfigDict(extra="forbid"))(cls)
    validated = cls.__init__

    @functools.wraps(validated)
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        try:
            validated(self, *args, **kwargs)
        except ValidationError as exc:
            given = dict(zip(fields_of(cls), args)) | kwargs
            raise InvalidParams(explain(exc, cls, given)) from None

    cls.__init__ = __init__
    return cls


def fields_of(cls: type) -> dict[str, FieldInfo]:
    """{name: field} of a pydantic dataclass or model, in declaration order."""
    return dict(getattr(cls, "__pydantic_fields__", None) or cls.model_fields)


def bounds(info: FieldInfo | list[Any]) -> dict[str, Any]:
    """The bounds (``ge``, ``gt``, ``le``, ``lt``) a field (or a list of constraints) declares."""
    found: dict[str, Any] = {}
    for m in info.metadata if isinstance(info, FieldInfo) else info:
        if isinstance(m, FieldInfo):
            found |= bounds(m)
        for key in BOUNDS:
            if getattr(m, key, None) is not None:
                found[key] = getattr(m, key)
    return found


def interval(b: Mapping[str, Any]) -> str:
    """``[0, 1]``, ``(0, 1]``, ``>= 0``, ... of declared bounds."""
    low, high = b.get("ge", b.get("gt")), b.get("le", b.get("lt"))
    if low is not None and high is not None:
        return f"{'[' if 'ge' in b else '('}{low:g}, {high:g}{']' if 'le' in b else ')'}"
    if low is not None:
        return f"{'>=' if 'ge' in b else '>'} {low:g}"
    return f"{'<=' if 'le' in b else '<'} {high:g}" if high is not None else ""


def explain(exc: ValidationError, cls: type, given: Mapping[str, Any] | None = None) -> str:
    """pydantic's refusal of ``cls``'s fields as readable lines joined by ``; ``: ``name must be
    <what its declaration allows>, got <value>`` for a field (``learner.epsilon ...`` for a
    field of a nested set), the message itself for a check of the set's own (a validator's
    ValueError). ``given``: the values as passed (shown whole when an item of one is wrong)."""
    cls = _refused(cls, exc.title) or cls
    lines = [_line(e, e["loc"], cls, given or {}) for e in exc.errors()]
    return "; ".join(dict.fromkeys(lines))


def _refused(cls: type, title: str) -> type | None:
    """The set named ``title`` (the one pydantic refused): ``cls`` or a set nested in it."""
    if getattr(cls, "__name__", None) == title:
        return cls
    nested = (info.annotation for info in fields_of(cls).values() if _is_set(info.annotation))
    return next((found for tp in nested if (found := _refused(tp, title)) is not None), None)


def _line(error: Mapping[str, Any], loc: tuple, cls: type, given: Any, prefix: str = "") -> str:
    kind, fields = error["type"], fields_of(cls)
    if kind == "value_error":  # a validator's own message
        return str(error["ctx"]["error"])
    if not loc or loc[0] not in fields:  # the set as a whole, or a field it does not have
        return f"{prefix}{'.'.join(map(str, loc))}: {error['msg']}" if loc else error["msg"]
    name, info = loc[0], fields[loc[0]]
    whole = given.get(name, error["input"]) if isinstance(given, Mapping) else error["input"]
    annotation, metadata = info.annotation, list(info.metadata)
    if len(loc) > 1 and _is_set(annotation):  # a field of a nested set
        return _line(error, loc[1:], annotation, whole, f"{prefix}{name}.")
    name = prefix + name
    if len(loc) > 1 and _phrase_of(metadata) is None:  # an item of a tuple: its own bounds, if any
        item = _item(annotation, loc[1])
        if item is not None and kind in _BOUND_ERRORS:
            tp, constraints = _unwrap(item)
            return f"{name}[{loc[1]}] must be {_phrase(tp, constraints) or tp}, got {error['input']!r}"
    phrase = _phrase(annotation, metadata, typed=kind in _BOUND_ERRORS)
    if phrase is None:  # a type not put in words here: pydantic's own
        return f"{name}{''.join(f'[{p!r}]' for p in loc[1:])}: {error['msg']} (got {error['input']!r})"
    return f"{name} must be {phrase}, got {whole!r}"


def _is_set(tp: Any) -> bool:
    return isinstance(tp, type) and (hasattr(tp, "__pydantic_fields__") or hasattr(tp, "model_fields"))



def _phrase_of(metadata: list[Any]) -> str | None:
    return next((m.phrase for m in metadata if isinstance(m, Must)), None)


def _unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """(type, constraints) of a possibly ``Annotated`` type."""
    if get_origin(tp) is Annotated:
        inner, *metadata = get_args(tp)
        return inner, metadata
    return tp, []


def _item(annotation: Any, index: Any) -> Any:
    args = get_args(annotation) if get_origin(annotation) is tuple else ()
    return args[index] if isinstance(index, int) and index < len(args) and Ellipsis not in args else None


def _phrase(tp: Any, metadata: list[Any], typed: bool = True) -> str | None:
    """What a value of type ``tp`` under ``metadata`` must be, in words, or None for a type this
    does not put in words (``typed``: for a value of the right type, whose bounds are all there
    is to say)."""
    tp, more = _unwrap(tp)
    metadata = [*metadata, *more]
    b = bounds(metadata)
    own = _phrase_of(metadata)
    if own is not None:
        return own.format(interval=interval(b), low=b.get("ge", b.get("gt")), high=b.get("le", b.get("lt")))
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        phrases = [_phrase(a, metadata if len(options) == 1 else []) for a in options]
        if None in phrases:
            return None
        return " or ".join((["None"] if type(None) in get_args(tp) else []) + phrases)
    if origin is Literal:
        return "one of " + ", ".join(map(str, get_args(tp)))
    if origin is tuple:  # the items' own bounds are said item by item (see _line)
        args = get_args(tp)
        kinds = {_unwrap(a)[0] for a in args}
        what = "integers" if kinds == {int} else "numbers" if kinds <= {int, float} else "values"
        return f"{_COUNT.get(len(args), len(args))} {what}"
    if tp is bool:
        return "true or false"
    if tp is int:
        low = b["ge"] if "ge" in b else b["gt"] + 1 if "gt" in b else None
        high = b["le"] if "le" in b else b["lt"] - 1 if "lt" in b else None
        if low is not None and high is not None:
            return f"an integer in {low}..{high}"
        return "an integer" + (f" {interval(b)}" if b else "")
    if tp is float:
        if len(b) == 2:
            return f"in {interval(b)}" if typed else f"a number in {interval(b)}"
        return "a number" + (f" {interval(b)}" if b else "")
    return None
