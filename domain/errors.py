"""The domain's errors: what went wrong, in the domain's words, with no HTTP in them.

Every exception of the project derives from :class:`DomainError` through one of the kinds
below (e.g. ``SceneError(Invalid)``, ``ServiceError``'s ``ServiceUnreachable(ServiceError,
Unavailable)``); the kind says what sort of failure it is (:func:`kind_of`). Only the edges
turn a kind into something else: the HTTP edge (:mod:`services.common.http`) into a status,
the CLI (:mod:`trustlab.cli`) into an exit code, so the core imports without any web
framework. A class whose callers or tests catch a ValueError derives from it too
(``PatternError(Invalid, ValueError)``).
"""

from __future__ import annotations


class DomainError(Exception):
    """An error the caller caused or must be told of; the message names the problem."""

    @property
    def message(self) -> str:
        return str(self.args[0]) if self.args else self.__class__.__name__


class Invalid(DomainError):
    """The input is wrong (a field, a file, a value out of range)."""


class NotFound(DomainError):
    """What was asked for does not exist."""


class Conflict(DomainError):
    """The request does not fit the current state (a finished session, a scene without a candidate)."""


class TooLarge(DomainError):
    """The input is over a size limit."""


class WrongMediaType(DomainError):
    """The input is not of a type that can be read (e.g. not an image)."""


class Unauthorized(DomainError):
    """The request needs credentials it lacks."""


class Unavailable(DomainError):
    """Something the work needs (another service, the disk) cannot be used now."""


class UpstreamError(DomainError):
    """Another service answered, but not with something usable."""


class TimedOut(DomainError):
    """An answer that was waited for did not come in time."""


#: every kind of error, each a direct subclass of DomainError
KINDS: tuple[type[DomainError], ...] = (
    Invalid, NotFound, Conflict, TooLarge, WrongMediaType, Unauthorized, Unavailable, UpstreamError, TimedOut)


def kind_of(error: DomainError) -> type[DomainError]:
    """The kind of ``error``: the first of :data:`KINDS` in its class's method resolution order
    (so a class of two kinds is of the one it names first); DomainError for a class of none."""
    return next((cls for cls in type(error).__mro__ if cls in KINDS), DomainError)
