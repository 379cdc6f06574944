"""Errors of the analysis: bad or missing recordings, refused pickles.

They subclass :class:`services.common.http.DomainError`, so any API layer that hands a
path to the analysis answers them as JSON 4xx, and the CLI can print their message.
"""

from __future__ import annotations

from services.common.http import DomainError, Invalid, NotFound


class AnalysisError(DomainError):
    """Recorded data that cannot be analysed; the message names the file and the problem."""

    status = Invalid.status


class DataNotFound(AnalysisError):
    """A folder or file the analysis needs is absent."""

    status = NotFound.status


class RecordError(AnalysisError):
    """A run record (JSON or study pickle) is malformed."""


class UnsafePickleError(AnalysisError):
    """A pickle asked for a global outside the allow-list (it could run code)."""
