"""The error of a call to a TrustLab service, by its kind (kept apart from the clients, which
import the HTTP stacks: a session's retry rule and the core read it without them)."""

from __future__ import annotations

from typing import Any

from domain.errors import Unavailable, UpstreamError


class ServiceError(UpstreamError):
    """A call to a TrustLab service failed: it answered an error (``status``, its ``detail``), an
    UpstreamError; or nothing answered (``status`` None, :attr:`unreachable`), and the error is
    made as a :class:`ServiceUnreachable`, an Unavailable: the kind is the failure's."""

    def __new__(cls, message: str = "", *, url: str = "", status: int | None = None, detail: Any = None):
        if cls is ServiceError and status is None:
            cls = ServiceUnreachable
        return super().__new__(cls, message)

    def __init__(self, message: str = "", *, url: str = "", status: int | None = None, detail: Any = None):
        super().__init__(message)
        self.url = url
        self.status = status
        self.detail = detail

    @property
    def unreachable(self) -> bool:
        return self.status is None

    def __reduce__(self):  # pickled whole (a failed trial's error crosses processes), of the same kind
        return _service_error, (type(self), self.message, self.url, self.status, self.detail)


class ServiceUnreachable(Unavailable, ServiceError):
    """Nothing answered: the service is down, or not where its URL says."""


def _service_error(cls: type[ServiceError], message: str, url: str, status: int | None, detail: Any) -> ServiceError:
    return cls(message, url=url, status=status, detail=detail)
