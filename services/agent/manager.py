"""Runs sessions in the background: clients to the services, robots, tasks, progress feeds."""

from __future__ import annotations

import asyncio
import logging
import uuid
from collections import defaultdict

import httpx

from clients.pepper.factory import make_robot
from clients.pepper.profiles import is_simulated
from domain.errors import Conflict, Invalid, NotFound, TooLarge, Unavailable
from services.common.errors import ServiceError
from services.common.scene import session_scene
from services.instructors.client import InstructorsClient
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient

from .configs import UNFINISHED, choosing, experiment_configs, session_camera, session_config
from .schemas import ExperimentCreate, SessionCreate, shard_positions
from .session import RetryPolicy, SessionConfig, SessionRunner
from .settings import AgentSettings
from .slots import Slots
from .store import Store, StoreError
from .world import client_world

log = logging.getLogger("trustlab.agent")


class SessionManager:
    def __init__(self, settings: AgentSettings, store: Store,
                 transports: dict[str, httpx.AsyncBaseTransport] | None = None) -> None:
        self.settings, self.store = settings, store
        transports = transports or {}
        timeout = httpx.Timeout(settings.request_timeout, connect=3.0)
        self.memory = MemoryClient(settings.memory_url, transport=transports.get("memory"), timeout=timeout)
        self.screen = ScreenClient(settings.screen_url, transport=transports.get("screen"), timeout=timeout)
        self.instructors = InstructorsClient(settings.instructors_url, transport=transports.get("instructors"),
                                             timeout=timeout)
        self.tasks: dict[str, asyncio.Task] = {}
        self.slots = Slots(settings.max_concurrent)
        self.cancelling: set[str] = set()  #: sessions whose task is being cancelled by request
        self.watchers: dict[str, set[asyncio.Queue]] = defaultdict(set)
        self.resumed = 0  #: sessions found unfinished in the database at start, and resumed

    async def start(self) -> None:
        if self.settings.resume_on_start:
            for row in self.store.sessions(status=UNFINISHED):
                log.info("resuming session %s found %s after step %d", row["id"], row["status"], row["steps_done"])
                self.launch(row["id"])
                self.resumed += 1

    async def stop(self) -> None:
        for task in self.tasks.values():
            task.cancel()
        await asyncio.gather(*self.tasks.values(), return_exceptions=True)
        for client in (self.memory, self.screen, self.instructors):
            await client.aclose()

    async def scene(self) -> dict:
        """What a session needs to know of the scene it will look at."""
        try:
            layout = await self.screen.scene()
        except ServiceError as exc:
            raise Unavailable(f"cannot start a session: {exc}") from exc
        return session_scene(layout)

    async def perception(self) -> dict:
        """The perception of the memory the sessions will recall with (recorded with each, for
        the reports): its profile and parts."""
        try:
            info = await self.memory.memories()
        except ServiceError as exc:
            raise Unavailable(f"cannot start a session: {exc}") from exc
        if info.pipeline is None:  # a memory service that does not describe its parts yet
            return {"profile": info.perception, "order": info.order, "energy": info.energy}
        return info.pipeline.model_dump()

    async def check_instructor(self, *names: str) -> None:
        try:
            known = {i.name for i in await self.instructors.list()}
        except ServiceError as exc:
            raise Unavailable(f"cannot start a session: {exc}") from exc
        for name in names:
            if name not in known:
                raise Invalid(f"unknown instructor {name!r}; the instructor service offers {sorted(known)}")

    def config_for(self, req: SessionCreate | ExperimentCreate, instructor: str, seed: int, scene: dict,
                   iterations: int, run: int | None = None, memory: dict | None = None) -> SessionConfig:
        return session_config(req, instructor, seed, scene, iterations, run, default_robot=self.settings.robot,
                              memory=memory)

    def check_room(self, sessions: int, iterations: int, what: str) -> None:
        """Refuse a request past the step limit (413), or one the queue has no room for now (503)."""
        steps, limit = sessions * iterations, self.settings.max_steps
        if steps > limit:
            raise TooLarge(f"{what} asks for {steps:,} steps ({sessions} session(s) x {iterations:,} iterations); "
                           f"the agent takes at most {limit:,} in one request (TRUSTLAB_AGENT_MAX_STEPS)")
        capacity, most = self.settings.max_concurrent, self.settings.max_queued
        if sessions - capacity > most:
            raise TooLarge(f"{what} has {sessions} sessions: more than the agent ever holds at once "
                           f"({capacity} stepping, TRUSTLAB_AGENT_MAX_CONCURRENT, and {most} queued, "
                           "TRUSTLAB_AGENT_MAX_QUEUED); split it into shards")
        queued = len(self.slots.waiting)
        would_queue = sessions if queued else max(0, sessions - self.slots.free())
        if queued + would_queue > most:
            raise Unavailable(f"the agent is busy: {queued} session(s) wait for a slot and {what} would queue "
                          f"{would_queue} more, past its limit of {most} (TRUSTLAB_AGENT_MAX_QUEUED); try again "
                          "once the queue has drained, or cancel queued work (`trustlab sessions --status queued`, "
                          "`trustlab cancel ID`)")

    async def create_session(self, req: SessionCreate) -> str:
        self.check_room(1, req.iterations, "this session")
        entries, _ = choosing(req)
        await self.check_instructor(*([e["name"] for e in entries] or [req.instructor]))
        config = self.config_for(req, req.instructor, req.seed, await self.scene(), req.iterations,
                                 memory=await self.perception())
        session_id = uuid.uuid4().hex[:12]
        self.store.create_session(session_id, config.as_dict())
        self.launch(session_id)
        return session_id

    async def create_experiment(self, req: ExperimentCreate) -> tuple[str, list[str]]:
        sessions = 1 if req.trust_model is not None else len(req.instructors)
        positions = shard_positions(sessions * req.runs, *(req.shard or (0, 1)))
        self.check_room(len(positions), req.iterations, "this experiment")
        choosing(req)
        await self.check_instructor(*dict.fromkeys(req.instructors))
        scene, memory = await self.scene(), await self.perception()
        experiment_id = uuid.uuid4().hex[:12]
        configs = experiment_configs(req, experiment_id, scene, default_robot=self.settings.robot, memory=memory)
        ids = [session_id for session_id, _ in configs]
        self.store.create_experiment(experiment_id, req.model_dump(), ids)
        for session_id, config in configs:
            self.store.create_session(session_id, config.as_dict(), experiment_id)
        for session_id in ids:
            self.launch(session_id)
        return experiment_id, ids

    def launch(self, session_id: str) -> None:
        """Start the session now if a slot is free (status ``running``), else queue it (``queued``)."""
        task = self.tasks.get(session_id)
        if task is not None and not task.done():
            return
        row = self.store.session(session_id)
        robot = row["config"]["robot"]
        # the sessions of a real robot (or robot-sim) take turns: they all look at the main monitor
        admitted = self.slots.take(session_id, None if is_simulated(robot) else robot)
        status = "running" if admitted is None else "queued"
        if row["status"] != status:
            try:
                self.store.set_status(session_id, status)
            except StoreError as unrecorded:  # reported from memory; its steps cannot be written either
                log.error("session %s: its status %s could not be recorded: %s", session_id, status, unrecorded)
        self.tasks[session_id] = asyncio.create_task(self._run(session_id, admitted), name=f"session-{session_id}")

    def queue_position(self, session_id: str) -> int | None:
        return self.slots.position(session_id)

    async def resume(self, session_id: str) -> dict:
        row = self.store.session(session_id)
        if row is None:
            raise NotFound(f"no session {session_id!r}")
        if row["status"] in ("done", "cancelled"):
            raise Conflict(f"session {session_id} is {row['status']} ({row['steps_done']} steps); nothing to resume")
        self.launch(session_id)
        return self.store.session(session_id)

    async def cancel(self, session_ids: list[str]) -> None:
        """Stop the unfinished sessions, keep their steps, mark them ``cancelled``; done and failed
        sessions stay as they are.

        A session's task is cancelled where it awaits: a step is recorded in one transaction
        with no await inside, so the session stops between two steps, the one in flight dropped.
        """
        tasks = []
        # every task is told before any is awaited: a slot freed meanwhile goes to no session of these
        for session_id in session_ids:
            task = self.tasks.get(session_id)
            if task is not None and not task.done():
                self.cancelling.add(session_id)
                task.cancel()
                tasks.append(task)
        if tasks:
            await asyncio.wait(tasks)
        for session_id in session_ids:
            if session_id in self.cancelling:  # its task was cancelled before it ran: no cleanup of its own
                self.cancelling.discard(session_id)
                self.slots.release(session_id)
                self._publish(session_id, None)
            row = self.store.session(session_id)  # cancelled by now, unless it had no task (not resumed)
            if row is not None and row["status"] in UNFINISHED:
                self.store.set_status(session_id, "cancelled")

    async def cancel_session(self, session_id: str) -> dict:
        row = self.store.session(session_id)
        if row is None:
            raise NotFound(f"no session {session_id!r}")
        if row["status"] in ("done", "failed"):
            raise Conflict(f"session {session_id} is {row['status']} ({row['steps_done']} steps); nothing to cancel")
        await self.cancel([session_id])
        return self.store.session(session_id)

    async def cancel_experiment(self, experiment_id: str) -> None:
        experiment = self.store.experiment(experiment_id)
        if experiment is None:
            raise NotFound(f"no experiment {experiment_id!r}")
        await self.cancel(experiment["sessions"])

    async def _run(self, session_id: str, admitted: asyncio.Future | None) -> None:
        robot = None
        try:
            if admitted is not None:  # queued: wait for a slot (and for the robot, if real)
                await admitted
                self.store.set_status(session_id, "running")
            row = self.store.session(session_id)
            config = SessionConfig.from_dict(row["config"])
            # a simulated robot looks at a monitor of its own (concurrent sessions never see
            # each other's frames); a real robot looks at the physical, main monitor
            monitor = f"/monitors/{session_id}" if is_simulated(config.robot) else ""
            screen = ScreenClient(self.settings.screen_url + monitor, http=self.screen.http,
                                  timeout=self.screen.timeout)
            if is_simulated(config.robot):  # it films the frames of its monitor, fetched by the screen's client
                options = {"camera": session_camera(config), "frames": screen.frame_png,
                           "where": f"{screen.base_url}/frame.png"}
            else:  # NAOqi lets one name subscribe to the camera six times: one name per session
                options = {"name": "trustlab_" + session_id.replace("-", "_")}
            robot = make_robot(config.robot, **options)
            world = client_world(robot, screen, self.memory, self.instructors, config, self.settings.image_format,
                                 session_id)
            runner = SessionRunner(session_id, config, self.store, world,
                                   RetryPolicy(give_up_after=self.settings.retry_for),
                                   on_step=lambda record: self._publish(session_id, record))
            await runner.run()
        except asyncio.CancelledError:
            if session_id not in self.cancelling:
                raise  # the agent is stopping: the session stays unfinished and resumes next start
            self.cancelling.discard(session_id)
            log.info("session %s cancelled", session_id)
            try:
                self.store.set_status(session_id, "cancelled")
            except StoreError as unrecorded:
                log.error("session %s: its cancellation could not be recorded: %s", session_id, unrecorded)
        except Exception as exc:  # noqa: BLE001 - any failure ends the session, its steps kept
            log.exception("session %s failed", session_id)
            try:
                self.store.set_status(session_id, "failed", error=f"{type(exc).__name__}: {exc}")
            except StoreError as unrecorded:  # reported from memory until it can be written
                log.error("session %s: its failure could not be recorded either: %s", session_id, unrecorded)
        finally:
            self.slots.release(session_id)
            if robot is not None:
                await robot.close()
            self._publish(session_id, None)

    def _publish(self, session_id: str, record: dict | None) -> None:
        for queue in self.watchers.get(session_id, ()):
            queue.put_nowait(record)

    def watch(self, session_id: str) -> asyncio.Queue:
        queue: asyncio.Queue = asyncio.Queue()
        self.watchers[session_id].add(queue)
        return queue

    def unwatch(self, session_id: str, queue: asyncio.Queue) -> None:
        self.watchers[session_id].discard(queue)
        if not self.watchers[session_id]:
            del self.watchers[session_id]
