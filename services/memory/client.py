"""Typed async client of the memory-energy service."""

from __future__ import annotations

import numpy as np

from services.common.client import ServiceClient

from .schemas import MemoriesInfo, RecallResponse


class MemoryClient(ServiceClient):
    service = "memory service"

    async def memories(self) -> MemoriesInfo:
        return MemoriesInfo.model_validate(await self.get_json("/memories"))

    async def recall_pattern(self, pattern, *, seed: int = 0, max_sweeps: int | None = None) -> RecallResponse:
        body = {"pattern": np.asarray(pattern).astype(int).tolist(), "seed": seed}
        if max_sweeps:
            body["max_sweeps"] = max_sweeps
        response = await self.request("POST", "/recall", json=body)
        return RecallResponse.model_validate_json(response.content)

    async def recall_image(self, data: bytes, *, media_type: str = "image/png", seed: int = 0,
                           max_sweeps: int | None = None) -> RecallResponse:
        params = {"seed": seed} | ({"max_sweeps": max_sweeps} if max_sweeps else {})
        response = await self.request("POST", "/recall/image", content=data, params=params,
                                      headers={"content-type": media_type})
        return RecallResponse.model_validate_json(response.content)
