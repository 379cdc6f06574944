"""The domain's errors: what went wrong, in the domain's words, with no HTTP in them.

Core modules raise these (or subclasses of their own, e.g. ``SceneError(Invalid)``); the
kind a class derives from says what sort of failure it is. Only the HTTP edge
(:mod:`services.common.http`) turns a kind into a status, so the core imports without
any web framework.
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
