"""The memory-energy service: recall a perceived pattern, answer with its energy."""

from __future__ import annotations

from contextlib import asynccontextmanager
from typing import Annotated

from fastapi import Depends, FastAPI, Query, Request
from starlette.concurrency import run_in_threadpool

from domain.errors import Invalid, WrongMediaType
from domain.imaging import PNM_TYPES
from services.common.auth import require_token
from services.common.http import BodyLimitMiddleware, errors, install_error_handlers
from services.common.scene import default_scene, load_scene

from .bank import MemoryBank, decode_b64
from .schemas import MemoriesInfo, MemoriesUpdate, RecallRequest, RecallResponse
from .settings import MemorySettings

#: PNM (binary PGM/PPM) is the camera's raw pixels: what the agent sends, far cheaper than JPEG
IMAGE_TYPES = ("image/png", "image/jpeg", *PNM_TYPES.values())
#: images up to this size (a VGA camera frame in any of those, raw PPM included) are recalled on
#: the event loop: a recall costs less than a hop to the thread pool, and no threads contend for
#: the GIL with the caller's; bigger uploads go to the pool so that the loop keeps serving
INLINE_IMAGE_BYTES = 1_000_000


async def _bank(request: Request) -> MemoryBank:
    return request.app.state.bank


Bank = Annotated[MemoryBank, Depends(_bank)]


async def _recall_image(bank: MemoryBank, data: bytes, **options) -> RecallResponse:
    if len(data) <= INLINE_IMAGE_BYTES:
        return bank.recall_image(data, **options)
    return await run_in_threadpool(bank.recall_image, data, **options)


def create_app(settings: MemorySettings | None = None) -> FastAPI:
    settings = settings or MemorySettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        scene = load_scene(settings.scene) if settings.scene else default_scene()
        app.state.bank = MemoryBank.from_settings(scene, settings)
        app.state.bank.warm_up()
        yield

    app = FastAPI(title="TrustLab memory-energy service", version="0.1.0", lifespan=lifespan,
                  description="High-order Hopfield memory: the cost of recall is the robot's energy.")
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    install_error_handlers(app)
    needs_token = require_token()  # TRUSTLAB_TOKEN: changing the stored set needs it; recalls change nothing

    @app.get("/healthz")
    async def healthz(b: Bank) -> dict:
        return {"status": "ok", "service": "memory", "patterns": b.memory.count, "order": b.memory.order,
                "perception": b.perception, "energy": b.memory.energy, "pipeline": b.pipeline().model_dump()}

    @app.get("/memories", response_model=MemoriesInfo)
    async def memories(b: Bank) -> MemoriesInfo:
        return b.info

    @app.put("/memories", response_model=MemoriesInfo, dependencies=needs_token, responses=errors(415))
    async def put_memories(update: MemoriesUpdate, request: Request, b: Bank) -> MemoriesInfo:
        def build() -> MemoryBank:
            import numpy as np

            vectors = []
            for item in update.patterns:
                if item.pattern is not None:
                    vectors.append(np.asarray(item.pattern))
                else:
                    vectors.append(b.pattern_from_image(decode_b64(item.image_png_b64, item.name)))
            if len({v.shape for v in vectors}) != 1:
                raise Invalid("all stored patterns must have the same length")
            options = b.options() | ({"order": update.order} if update.order else {})
            return MemoryBank([p.name for p in update.patterns], np.stack(vectors), **options)

        request.app.state.bank = await run_in_threadpool(build)
        return request.app.state.bank.info

    @app.post("/recall", response_model=RecallResponse, responses=errors(409, 415))
    async def recall(req: RecallRequest, b: Bank) -> RecallResponse:
        if req.pattern is not None:
            return b.recall(req.pattern, seed=req.seed, max_sweeps=req.max_sweeps)
        data = decode_b64(req.image_png_b64, "image_png_b64")
        return await _recall_image(b, data, seed=req.seed, max_sweeps=req.max_sweeps)

    @app.post("/recall/image", response_model=RecallResponse, responses=errors(409, 415),
              openapi_extra={"requestBody": {"required": True, "content": {
                  t: {"schema": {"type": "string", "format": "binary"}} for t in IMAGE_TYPES}}})
    async def recall_image(request: Request, b: Bank,
                           seed: Annotated[int, Query(description="seeds the visiting order")] = 0,
                           max_sweeps: Annotated[int | None, Query(ge=1, le=100_000)] = None,
                           ) -> RecallResponse:
        media_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if media_type not in IMAGE_TYPES:
            raise WrongMediaType(f"send the image as one of {', '.join(IMAGE_TYPES)}, not {media_type or 'nothing'!r}")
        data = await request.body()
        if not data:
            raise Invalid("empty body: send the image bytes")
        return await _recall_image(b, data, seed=seed, max_sweeps=max_sweeps)

    return app
