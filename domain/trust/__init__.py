"""Trust models: whom the robot trusts among several instructors, and whom it asks.

One interface (:class:`~domain.trust.base.TrustModel`: observe an instructor's outcome after its
advice, the trust in each with an interval, choose whom to ask with the step's generator) and
the models behind it, one file each, named in :data:`MODELS`. :class:`~domain.trust.panel.Panel`
puts a model and its instructors in a session's place (``domain.step``). No I/O, no HTTP.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from domain.errors import Invalid
from domain.params import fields_of
from domain.trust.base import LEVEL, Trust, TrustModel
from domain.trust.bayes_net import BayesNet
from domain.trust.beta import Beta
from domain.trust.cumulative import Cumulative
from domain.trust.latent import Latent
from domain.trust.thompson import Thompson

#: name -> model, in the order reports list them (the study's rule first)
MODELS: dict[str, type[TrustModel]] = {m.name: m for m in (Cumulative, Beta, Thompson, BayesNet, Latent)}

__all__ = ["LEVEL", "MODELS", "Trust", "TrustModel", "UnknownModel", "make_model", "model_params", "parse_spec"]


class UnknownModel(Invalid, ValueError):
    """A trust model no entry of MODELS names."""


def model_class(name: str) -> type[TrustModel]:
    try:
        return MODELS[name]
    except KeyError:
        raise UnknownModel(f"unknown trust model {name!r}; the models are: {', '.join(MODELS)}") from None


def model_params(name: str, given: Mapping[str, Any] | None = None) -> Any:
    """The parameter set of model ``name`` from ``given`` (defaults filled); InvalidParams naming a
    value out of its bounds or a parameter the model does not take."""
    cls = model_class(name)
    given = dict(given or {})
    unknown = sorted(set(given) - set(fields_of(cls.Params)))
    if unknown:
        takes = ", ".join(fields_of(cls.Params)) or "none"
        raise Invalid(f"trust model {name!r} takes no parameter {unknown[0]!r} (it takes: {takes})")
    return cls.Params(**given)


def make_model(name: str, n: int, params: Mapping[str, Any] | None = None) -> TrustModel:
    """Model ``name`` over ``n`` instructors."""
    return model_class(name)(n, model_params(name, params))


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``name[:key=value[:key=value...]]`` (``beta:forgetting=0.9``) -> (name, params), each value
    read as its field's type; refused naming what is wrong."""
    name, *pairs = (part.strip() for part in spec.strip().split(":"))
    fields = fields_of(model_class(name).Params)
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or key not in fields:
            takes = ", ".join(fields) or "none"
            raise Invalid(f"trust model {spec!r}: give key=value pairs of its parameters ({takes}), not {pair!r}")
        out[key] = _value(fields[key].annotation, raw, f"{name}.{key}")
    model_params(name, out)  # checked now, naming a bound
    return name, out


def _value(annotation: Any, raw: str, where: str) -> Any:
    kind = annotation if isinstance(annotation, type) else type(None)
    try:
        if kind is bool:
            if raw.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(raw)
            return raw.lower() in ("true", "1", "yes")
        if kind is int:
            return int(raw)
        return float(raw)
    except ValueError:
        raise Invalid(f"{where} must be {'true or false' if kind is bool else 'a number'}, got {raw!r}") from None
