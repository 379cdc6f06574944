"""Domain errors carry no status; the edge gives each kind its own, and a class that is of two
kinds answers with the one it names first."""

from __future__ import annotations

import pytest

from domain import errors
from domain.imaging import ImageError, ImageTooLarge, NotAnImage
from domain.records import AnalysisError, DataNotFound
from services.agent.store import StoreError
from services.common.auth import Unauthorized
from services.common.http import STATUS, headers_of, status_of
from services.instructors.scene_cache import ScreenRefused, ScreenUnavailable


@pytest.mark.parametrize("error, status", [
    (errors.DomainError("x"), 422),
    (ImageError("x"), 422),
    (NotAnImage("x"), 415),
    (ImageTooLarge("x"), 413),
    (AnalysisError("x"), 422),
    (DataNotFound("x"), 404),
    (StoreError("x"), 503),
    (ScreenUnavailable("x"), 503),
    (ScreenRefused("x"), 502),
    (Unauthorized("x"), 401),
])
def test_each_error_answers_with_the_status_of_its_kind(error, status):
    assert status_of(error) == status


def test_every_kind_has_a_status_and_no_error_carries_one():
    kinds = {c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, errors.DomainError)}
    assert kinds - {errors.DomainError} == set(STATUS)
    assert not any(hasattr(k, "status") for k in kinds)


def test_only_unauthorized_sends_a_header():
    assert headers_of(Unauthorized("x")) == {"WWW-Authenticate": 'Bearer realm="trustlab"'}
    assert headers_of(errors.NotFound("x")) is None
