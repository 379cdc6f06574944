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


#: exceptions that must be the framework's own to work: raised inside Starlette's body reading
FRAMEWORK_OWN = {"services.common.http._BodyTooLarge"}
#: the root of them all
ROOTS = {"domain.errors.DomainError"}


def _exception_classes() -> list[tuple[str, type]]:
    """Every exception class the project defines (found by reading the source, then imported)."""
    import ast
    import importlib

    from trustlab.layers import modules

    found = []
    for name, path in modules().items():
        tree = ast.parse(path.read_text())
        classes = [node.name for node in ast.walk(tree) if isinstance(node, ast.ClassDef) and node.bases]
        if not classes:
            continue
        try:
            module = importlib.import_module(name)
        except ImportError:  # an optional extra (qi, Ray) not installed
            continue
        found += [(f"{name}.{c}", getattr(module, c)) for c in classes
                  if isinstance(getattr(module, c, None), type) and issubclass(getattr(module, c), BaseException)]
    return found


def test_every_project_exception_is_of_one_kind_under_the_one_root():
    classes = _exception_classes()
    assert {"services.common.errors.ServiceError", "trustlab.experiment.ExperimentError",
            "clients.pepper.robot.RobotError", "trustlab.sweep.config.SweepConfigError"} <= {n for n, _ in classes}
    strays = [name for name, cls in classes if name not in FRAMEWORK_OWN | ROOTS
              and not (issubclass(cls, errors.DomainError) and any(issubclass(cls, k) for k in errors.KINDS))]
    assert strays == []


def test_a_service_error_is_of_the_kind_of_its_failure():
    import pickle

    from services.common.errors import ServiceError, ServiceUnreachable

    down = ServiceError("memory at http://127.0.0.1:8001 unreachable", url="http://127.0.0.1:8001/recall")
    refused = ServiceError("memory answered 404", url="http://127.0.0.1:8001/x", status=404, detail="no x")
    assert isinstance(down, ServiceUnreachable) and down.unreachable and errors.kind_of(down) is errors.Unavailable
    assert type(refused) is ServiceError and not refused.unreachable and refused.detail == "no x"
    assert errors.kind_of(refused) is errors.UpstreamError and isinstance(down, ServiceError)
    assert (status_of(down), status_of(refused)) == (503, 502)
    again = pickle.loads(pickle.dumps(refused))  # a failed trial's error crosses processes (Ray)
    assert (type(again), again.status, again.url, again.message) == (ServiceError, 404, refused.url, refused.message)
    assert type(pickle.loads(pickle.dumps(down))) is ServiceUnreachable


@pytest.mark.parametrize("error, kind", [
    ("trustlab.experiment.OptionsError", errors.Invalid),
    ("trustlab.experiment.ExperimentError", errors.Unavailable),
    ("trustlab.control.AgentUnreachable", errors.Unavailable),
    ("trustlab.control.ControlError", errors.UpstreamError),
    ("domain.records.DataNotFound", errors.NotFound),
    ("domain.params.InvalidParams", errors.Invalid),
])
def test_the_kind_is_the_one_a_class_names_first(error, kind):
    import importlib

    module, _, name = error.rpartition(".")
    assert errors.kind_of(getattr(importlib.import_module(module), name)("x")) is kind
