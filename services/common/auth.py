"""The optional shared token: with ``TRUSTLAB_TOKEN`` set, state-changing endpoints need it.

Each app calls :func:`require_token` once in ``create_app`` (the token is read from the
environment then) and puts the dependencies it returns on the routes that change state
(``PUT /memories``, ``/open``, ``/command``, sessions, experiments, the console's
answer). Reads (GETs), ``/healthz`` and the kiosk page stay open, so a monitor and
health checks work with no credentials. The clients (:class:`ServiceClient`) send the
token as ``Authorization: Bearer <token>`` when the variable is set.

The token is compared in constant time and never logged or echoed: a refusal says
what is missing, not what was sent.
"""

import hmac
import logging
import os

from domain.errors import Unauthorized

TOKEN_ENV = "TRUSTLAB_TOKEN"

log = logging.getLogger("trustlab.auth")


def configured_token() -> str | None:
    """The shared token from the environment, or None when the services run open."""
    return os.environ.get(TOKEN_ENV) or None


def auth_headers(token: str | None = None) -> dict[str, str]:
    """The header a client sends: ``token``, else the environment's; empty when there is none."""
    token = token or configured_token()
    return {"Authorization": f"Bearer {token}"} if token else {}


def require_token(token: str | None = None) -> list:
    """A route's ``dependencies``: one that refuses (401) a request without the shared token.

    ``token`` defaults to ``TRUSTLAB_TOKEN`` read now; with none, no dependency at all:
    every request passes, the OpenAPI document declares no security, and the hot
    ``/command`` route resolves one dependency fewer per step.
    """
    expected = (token or configured_token() or "").encode()
    if not expected:
        return []
    # FastAPI only here (evaluated annotations: no __future__ import): a client reads the token, not a route
    from fastapi import Depends, Request
    from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

    bearer = HTTPBearer(auto_error=False, description=f"the shared token ({TOKEN_ENV})")

    async def check(request: Request,
                    credentials: HTTPAuthorizationCredentials | None = Depends(bearer)) -> None:
        if credentials is None:
            reason = "no bearer token"
        elif hmac.compare_digest(credentials.credentials.encode(), expected):
            return
        else:
            reason = "a wrong bearer token"
        client = request.client.host if request.client else "?"
        log.warning("refused %s %s from %s: %s", request.method, request.url.path, client, reason)
        raise Unauthorized(f"{request.method} {request.url.path} changes state and needs the shared token: "
                           f"send 'Authorization: Bearer <token>' ({TOKEN_ENV}); got {reason}")

    return [Depends(check)]
