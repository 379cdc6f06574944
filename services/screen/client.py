"""Typed async client of the screen service (what the robot, the camera and the instructors use).

    async with ScreenClient("http://127.0.0.1:8003") as screen:
        frame = await screen.command("Open 13")
        png, number = await screen.frame_png()

Failures are :class:`~services.common.errors.ServiceError` (``status`` None when the
service could not be reached).
"""

from __future__ import annotations

from services.common.client import ServiceClient
from services.screen.schemas import FRAME_HEADER, Frame, SceneLayout


class ScreenClient(ServiceClient):
    service = "screen"

    async def scene(self, *, if_none_match: str | None = None) -> SceneLayout | None:
        """The scene's layout; with ``if_none_match`` (a fingerprint), None when it is unchanged."""
        headers = {"If-None-Match": f'"{if_none_match}"'} if if_none_match else {}
        response = await self.request("GET", "/scene", headers=headers)
        if response.status_code == 304:
            return None
        return SceneLayout.model_validate(response.json())

    async def scene_png(self) -> bytes:
        return (await self.request("GET", "/scene.png")).content

    async def cell_png(self, cell: int) -> bytes:
        return (await self.request("GET", f"/cells/{cell}.png")).content

    async def open(self, cell: int) -> Frame:
        return Frame.model_validate((await self.request("POST", f"/open/{cell}")).json())

    async def command(self, text: str) -> Frame:
        # sent as is: the service, not the client, judges the command (and says why it refuses)
        response = await self.request("POST", "/command", json={"text": text})
        return Frame.model_validate(response.json())

    async def frame(self) -> Frame:
        return Frame.model_validate(await self.get_json("/frame"))

    async def frame_png(self) -> tuple[bytes, int]:
        """The PNG the monitor shows now and its frame number."""
        response = await self.request("GET", "/frame.png")
        return response.content, int(response.headers[FRAME_HEADER])
