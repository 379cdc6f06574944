"""Errors of the analysis: bad or missing recordings, refused pickles.

They subclass :class:`services.common.errors.DomainError`, so any API layer that hands a
path to the analysis answers them as JSON 4xx, and the CLI can print their message.
"""

from __future__ import annotations

from services.common.errors import Invalid, NotFound


class AnalysisError(Invalid):
    """Recorded data that cannot be analysed; the message names the file and the problem."""


class DataNotFound(NotFound, AnalysisError):
    """A folder or file the analysis needs is absent."""


class RecordError(AnalysisError):
    """A run record (JSON or study pickle) is malformed."""


class UnsafePickleError(AnalysisError):
    """A pickle asked for a global outside the allow-list (it could run code)."""
