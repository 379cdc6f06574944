"""The instructor service's caregivers: one per (caregiver, learner session), persisted.

A caregiver (``domain/caregiver.py``) is created for a learner session with
the learner's run seed and initial cell (its first look), then the agent reports each of
the learner's steps: the caregiver looks at the same cell (the screen service's picture of
it, filmed by its own simulated Pepper camera, recalled by the memory service with its own
draws) and learns. Every look and step is written to SQLite before it is answered, and a
caregiver not in memory (after a restart) is rebuilt by replaying its records: a killed
service loses nothing a session needs.
"""

from __future__ import annotations

import asyncio
import json
import sqlite3
import threading
from pathlib import Path
from typing import Any

import numpy as np

from clients.pepper.factory import make_robot
from clients.pepper.profiles import run_camera
from clients.pepper.robot import RobotError
from domain.caregiver import (
    CAREGIVERS,
    Caregiver,
    CaregiverStep,
    Transition,
    caregiver_seed,
    check_trust,
    follow,
    look,
)
from domain.command import parse_command
from domain.errors import Conflict, Invalid, NotFound, Unavailable, UpstreamError
from domain.imaging import encode_pnm, pnm_media_type
from domain.sarsa import LearnerParams
from domain.step import Perception, World
from services.common.errors import ServiceError
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient

ROBOT = "sim:pepper"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS caregivers (
    name TEXT NOT NULL, session TEXT NOT NULL, seed INTEGER NOT NULL, state INTEGER NOT NULL,
    n_states INTEGER NOT NULL, trust TEXT, start TEXT NOT NULL, PRIMARY KEY (name, session));
CREATE TABLE IF NOT EXISTS caregiver_steps (
    name TEXT NOT NULL, session TEXT NOT NULL, step INTEGER NOT NULL, record TEXT NOT NULL,
    PRIMARY KEY (name, session, step));
"""


class CaregiverStore:
    """The caregivers' creations and steps in one SQLite file (WAL; one writer at a time)."""

    def __init__(self, path: str | Path) -> None:
        if str(path) != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.executescript(_SCHEMA)
        self._lock = threading.Lock()

    def close(self) -> None:
        self._db.close()

    def create(self, name: str, session: str, seed: int, state: int, n_states: int, trust: list | None,
               start: dict) -> None:
        with self._lock:
            self._db.execute("INSERT INTO caregivers VALUES (?, ?, ?, ?, ?, ?, ?)",
                             (name, session, seed, state, n_states, None if trust is None else json.dumps(trust),
                              json.dumps(start)))

    def caregiver(self, name: str, session: str) -> dict | None:
        row = self._db.execute("SELECT seed, state, n_states, trust, start FROM caregivers WHERE name=? AND session=?",
                               (name, session)).fetchone()
        if row is None:
            return None
        seed, state, n_states, trust, start = row
        return {"seed": seed, "state": state, "n_states": n_states,
                "trust": None if trust is None else json.loads(trust), "start": json.loads(start)}

    def add_step(self, name: str, session: str, record: CaregiverStep) -> None:
        with self._lock:
            self._db.execute("INSERT INTO caregiver_steps VALUES (?, ?, ?, ?)",
                             (name, session, record.step, json.dumps(record.as_dict())))

    def steps(self, name: str, session: str) -> list[CaregiverStep]:
        rows = self._db.execute("SELECT record FROM caregiver_steps WHERE name=? AND session=? ORDER BY step",
                                (name, session)).fetchall()
        return [CaregiverStep.from_dict(json.loads(r[0])) for r in rows]


class CellScreen:
    """What the caregiver's camera films: the screen service's picture of the cell it was told to open.

    A screen of its own (the learner's monitor is never touched): "Open k" sets the cell, and
    each opening is a new frame.
    """

    def __init__(self, screen: ScreenClient, n_cells: int) -> None:
        self.screen, self.n_cells = screen, n_cells
        self.cell, self.frame = 0, 0
        self._pictures: dict[int, bytes] = {}

    async def command(self, text: str) -> int:
        self.cell = parse_command(text, self.n_cells)
        self.frame += 1
        return self.frame

    async def frame_png(self) -> tuple[bytes, int]:
        picture = self._pictures.get(self.cell)
        if picture is None:
            picture = self._pictures[self.cell] = await self.screen.cell_png(self.cell)
        return picture, self.frame


class ServiceMemory:
    """The caregiver's recall: the memory service, handed its camera's raw pixels."""

    def __init__(self, memory: MemoryClient) -> None:
        self.memory = memory

    async def recall(self, image: np.ndarray, *, seed: int):
        return await self.memory.recall_image(encode_pnm(image), media_type=pnm_media_type(image), seed=seed)


class Caregivers:
    """Every caregiver of the service, by (name, session): made, rebuilt from the store, reported to."""

    def __init__(self, db: str | Path, screen: ScreenClient, memory: MemoryClient, *,
                 default_trust: np.ndarray | None = None, params: LearnerParams | None = None) -> None:
        self.db, self.screen, self.memory = db, screen, memory
        self._store: CaregiverStore | None = None
        self.default_trust, self.params = default_trust, params or LearnerParams()
        self._live: dict[tuple[str, str], tuple[Caregiver, World]] = {}
        self._locks: dict[tuple[str, str], asyncio.Lock] = {}
        self._perception: str | None = None  #: the memory's profile, asked once

    @property
    def store(self) -> CaregiverStore:
        """Opened on first use: a service nobody asks for a caregiver writes no file."""
        if self._store is None:
            self._store = CaregiverStore(self.db)
        return self._store

    async def _world(self, n_cells: int, seed: int) -> World:
        """The caregiver's robot, filming as an agent's session would: its profile's camera under
        the memory's perception, in the light of its own run (its seed tree's)."""
        if self._perception is None:
            self._perception = (await _seeing(self.memory.memories())).perception
        screen = CellScreen(self.screen, n_cells)
        camera = run_camera({}, ROBOT, self._perception, caregiver_seed(seed))
        robot = make_robot(ROBOT, frames=screen.frame_png, camera=camera, where=f"{self.screen.base_url}/cells")
        return World(robot, screen, ServiceMemory(self.memory), None)

    def _lock(self, key: tuple[str, str]) -> asyncio.Lock:
        return self._locks.setdefault(key, asyncio.Lock())

    @staticmethod
    def kind(name: str) -> str:
        if name not in CAREGIVERS:
            raise NotFound(f"unknown caregiver {name!r}; the caregivers are: {', '.join(CAREGIVERS)}")
        return CAREGIVERS[name]

    def _make(self, name: str, n_states: int, seed: int, trust: Any) -> Caregiver:
        kind = self.kind(name)
        if kind != "base" and trust is None:
            if self.default_trust is None:
                raise Invalid(f"{name} starts from the trust component: give \"trust\" (a {n_states}x{n_states} Q "
                              "matrix) or start the service with TRUSTLAB_INSTRUCTORS_TRUST_FILE")
            trust = self.default_trust
        return Caregiver(kind, n_states, caregiver_seed(seed), trust=None if kind == "base" else trust,
                         params=self.params)

    async def create(self, name: str, session: str, *, seed: int, state: int, n_states: int,
                     trust: list | None) -> tuple[Caregiver, bool]:
        """The caregiver of ``session`` having looked at the learner's first cell; (it, made now).

        The same creation again answers the caregiver made before (a retried request);
        another with other values is a conflict."""
        key = (name, session)
        async with self._lock(key):
            known = self.store.caregiver(name, session)
            if known is not None:
                if (known["seed"], known["state"], known["n_states"]) != (seed, state, n_states) or \
                        (trust is not None and known["trust"] != np.asarray(trust, dtype=float).tolist()):
                    raise Conflict(f"{name} of session {session!r} exists with other values (seed "
                                   f"{known['seed']}, state {known['state']}); a session has one caregiver")
                return (await self._get(key)), False
            if not 0 <= state < n_states:
                raise Invalid(f"state {state} is out of range: the scene has cells 0 to {n_states - 1}")
            if trust is not None:
                trust = check_trust(trust, n_states).tolist()
            caregiver = self._make(name, n_states, seed, trust)
            world = await self._world(n_states, seed)
            first = await _seeing(look(world, caregiver, state, 0))
            caregiver.begin(first)
            self.store.create(name, session, seed, state, n_states, trust, first.__dict__)
            self._live[key] = (caregiver, world)
            return caregiver, True

    async def get(self, name: str, session: str) -> Caregiver:
        self.kind(name)
        async with self._lock((name, session)):
            return await self._get((name, session))

    async def _get(self, key: tuple[str, str]) -> Caregiver:
        live = self._live.get(key)
        if live is not None:
            return live[0]
        known = self.store.caregiver(*key)
        if known is None:
            raise NotFound(f"no {key[0]} for session {key[1]!r}: POST /instructors/{key[0]}/sessions first")
        caregiver = self._make(key[0], known["n_states"], known["seed"], known["trust"])
        caregiver.begin(Perception(**known["start"]))
        for record in self.store.steps(*key):
            caregiver.apply(record)
        world = await self._world(known["n_states"], known["seed"])
        world.screen.frame = caregiver.steps_done + 1  # one frame a look: the first, then one a step
        self._live[key] = (caregiver, world)
        return caregiver

    async def report(self, name: str, session: str, learner: Transition) -> CaregiverStep:
        """The learner's step: the caregiver looks at the same cell and learns. A step reported
        again (a retry) answers its record; a step out of order is a conflict."""
        self.kind(name)
        key = (name, session)
        async with self._lock(key):
            caregiver = await self._get(key)
            if learner.step <= caregiver.steps_done:
                before = self.store.steps(name, session)[learner.step - 1]
                if (before.state, before.action, before.next_action, before.learner_reward) != \
                        (learner.state, learner.action, learner.next_action, learner.reward):
                    raise Conflict(f"step {learner.step} of session {session!r} was reported before with another "
                                   "transition")
                return before
            if learner.step != caregiver.steps_done + 1 or learner.state != caregiver.state:
                raise Conflict(f"step {learner.step} from state {learner.state} does not follow step "
                               f"{caregiver.steps_done} at state {caregiver.state}: report the steps in order")
            if not 0 <= learner.action < caregiver.n_states or not 0 <= learner.next_action < caregiver.n_states:
                raise Invalid(f"action and next_action must be cells 0 to {caregiver.n_states - 1}")
            record = await _seeing(follow(self._live[key][1], caregiver, learner))
            self.store.add_step(name, session, record)
            caregiver.apply(record)
            return record

    async def aclose(self) -> None:
        for _, world in self._live.values():
            await world.robot.close()
        self._live.clear()
        if self._store is not None:
            self._store.close()
            self._store = None


async def _seeing(looking):
    """A caregiver's look, its failures as the service's: the screen or memory unreachable 503, refusing 502."""
    try:
        return await looking
    except ServiceError as exc:
        if exc.unreachable:
            raise Unavailable(f"the caregiver cannot look: {exc}") from exc
        raise UpstreamError(f"the caregiver cannot look: {exc}") from exc
    except RobotError as exc:  # its camera could not get the screen's picture of the cell
        raise Unavailable(f"the caregiver cannot look: {exc}") from exc


def load_trust_file(path: str | Path) -> np.ndarray:
    """A trust component file: a Q matrix (``.npy``) or a run record of this system (``run_<k>.json``)."""
    from domain.records import RunRecord

    path = Path(path)
    if path.suffix == ".npy":
        try:
            q = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise Invalid(f"{path}: not a readable .npy Q matrix ({exc})") from exc
    elif path.suffix == ".json":
        q = RunRecord.load(path).q
    else:
        raise Invalid(f"{path}: a trust component file is a Q matrix (.npy) or a run record (.json)")
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[0] != q.shape[1]:
        raise Invalid(f"{path}: the trust component must be a square matrix, got shape {q.shape}")
    return q
