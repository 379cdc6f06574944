"""The scene as the instructors know it: learnt from the screen service, kept fresh cheaply.

The layout is fetched once, then revalidated with its ETag (the scene's fingerprint) when
it is older than ``ttl`` seconds: a 304 costs the screen almost nothing, and a changed
scene (a new scene folder) changes the advice with no configuration here.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from domain.errors import Unavailable, UpstreamError
from services.common.errors import ServiceError
from services.instructors.strategies import SceneView
from services.screen.client import ScreenClient
from services.screen.schemas import SceneLayout


class ScreenUnavailable(Unavailable):
    """The screen service could not be asked for the scene."""


class ScreenRefused(UpstreamError, ScreenUnavailable):
    """The screen service answered, but not with the scene."""


class SceneCache:
    def __init__(
        self, screen: ScreenClient, ttl: float, *, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self._screen = screen
        self._ttl = ttl
        self._clock = clock
        self._lock = asyncio.Lock()
        self._known: tuple[SceneLayout, SceneView] | None = None
        self._checked = 0.0

    async def get(self) -> tuple[SceneLayout, SceneView]:
        async with self._lock:  # one revalidation at a time, however many requests wait
            if self._known is None or self._clock() - self._checked >= self._ttl:
                self._known = await self._refresh(self._known)
                self._checked = self._clock()
            return self._known

    async def _refresh(self, known: tuple[SceneLayout, SceneView] | None) -> tuple[SceneLayout, SceneView]:
        try:
            fresh = await self._screen.scene(if_none_match=known[0].fingerprint if known else None)
        except ServiceError as exc:
            if exc.unreachable:
                raise ScreenUnavailable(
                    f"the screen service at {self._screen.base_url} is unreachable, so the "
                    f"instructors cannot know the scene: {exc}"
                ) from exc
            raise ScreenRefused(f"the screen service refused the scene: {exc}") from exc
        if fresh is None:  # 304: unchanged
            return known
        return fresh, SceneView.of(fresh)
