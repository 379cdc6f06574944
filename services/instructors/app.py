"""The instructor service: the study's online instructors, each an HTTP endpoint (port 8002).

``GET /instructors/{name}/suggest?state=S[&seed=K][&reliability=p]`` answers
``{"instructor", "state", "next_state", "seed", "params", "scene"}``. The seed comes from
``?seed=`` or the ``X-TrustLab-Seed`` header (the query wins); with one, the answer is a
pure function of (instructor, state, seed, params) on a given scene; without, every call
draws fresh from the service's generator. Refusals: unknown instructor 404 (checked
first); state, seed or a param malformed or out of range 422; a scene with nothing to
suggest 409; no click in the console in time 504; the screen service unreachable 503.

The caregivers (``caregiver-tom``, ``caregiver-trust``, ``caregiver-base``:
``domain/caregiver.py``) are simulated robots advising one learner session
each: ``POST /instructors/{caregiver}/sessions`` makes one (the learner's seed and initial
cell), ``POST /instructors/{caregiver}/sessions/{session}/steps`` reports each of the
learner's steps (the caregiver looks at the same cell and learns), ``GET
/instructors/{caregiver}/suggest?state=S&session=ID`` asks it, ``GET
/instructors/{caregiver}/sessions/{session}`` shows its Q and theory of mind. Their state
is in SQLite (``TRUSTLAB_INSTRUCTORS_CAREGIVER_DB``), rebuilt from it after a restart.
"""

from __future__ import annotations

import re
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Annotated

import httpx
import numpy as np
from fastapi import Depends, FastAPI, Request, Response
from fastapi.responses import HTMLResponse

from domain.caregiver import CAREGIVERS, DESCRIPTIONS
from domain.errors import Invalid, NotFound
from services.common.auth import require_token
from services.common.http import BodyLimitMiddleware, errors, install_error_handlers
from services.instructors.caregivers import Caregivers, load_trust_file
from services.instructors.console import HUMAN, HUMAN_DESCRIPTION, Console
from services.instructors.console_page import console_html
from services.instructors.scene_cache import SceneCache
from services.instructors.schemas import (
    SEED_HEADER,
    Answer,
    Answered,
    CaregiverCreate,
    CaregiverInfo,
    CaregiverReport,
    CaregiverStepInfo,
    CaregiverSuggestion,
    ConsoleState,
    Health,
    InstructorInfo,
    InstructorList,
    PendingQuestion,
    Suggestion,
)
from services.instructors.settings import InstructorSettings
from services.instructors.strategies import MAX_STEP, STRATEGIES, STRATEGY_PARAMS, Strategy, advice_rng
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient

MAX_SEED = 2**64 - 1
_INTEGER = re.compile(r"-?[0-9]{1,30}")
MAX_BODY_BYTES = 65536  # console answers and reports are tiny; a trust component (20 x 20 floats) ~10 kB

INSTRUCTORS = [
    *(
        InstructorInfo(
            name=s.name,
            description=s.description,
            params={
                k: f"{p.description}, {p.low:g}..{p.high:g} (default {p.default:g})"
                for k, p in s.params.items()
            },
        )
        for s in STRATEGIES.values()
    ),
    InstructorInfo(name=HUMAN, description=HUMAN_DESCRIPTION),
    *(InstructorInfo(name=name, description=DESCRIPTIONS[name],
                     params={"session": "the learner session it advises (required)"}) for name in CAREGIVERS),
]


_INTEGER_TEXT = {"type": "string", "pattern": "^" + _INTEGER.pattern + "$"}
#: the suggest route's query and header, as its document declares them: the handler reads and
#: checks them itself, so that an unknown instructor is a 404 whatever else is wrong
SUGGEST_PARAMETERS = [
    {"name": "state", "in": "query", "required": True, "schema": _INTEGER_TEXT,
     "description": "the cell the robot is at: 0 to the scene's cells - 1"},
    {"name": "seed", "in": "query", "required": False, "schema": _INTEGER_TEXT,
     "description": "makes the answer repeat: 0 to 2**64-1"},
    {"name": "reliability", "in": "query", "required": False, "schema": {"type": "string"},
     "description": "mixed and scheduled only: P(reliable), a number in [0, 1]"},
    *({"name": name, "in": "query", "required": False, "schema": {"type": "string"},
       "description": f"scheduled only: {STRATEGIES['scheduled'].params[name].description}"}
      for name in ("reliability_after", "after", "over")),
    {"name": "step", "in": "query", "required": False, "schema": _INTEGER_TEXT,
     "description": f"the learner's step, 0 to {MAX_STEP}: advice on a schedule (scheduled) reads it, the "
                    "others ignore it"},
    {"name": "session", "in": "query", "required": False, "schema": {"type": "string"},
     "description": "caregivers only (required): the learner session the caregiver advises"},
    {"name": SEED_HEADER, "in": "header", "required": False, "schema": _INTEGER_TEXT,
     "description": "the seed, when the query gives none"},
]


def _int(name: str, raw: str) -> int:
    if not _INTEGER.fullmatch(raw):  # stricter than int(): no spaces, no "1_0"
        raise Invalid(f"{name} must be an integer (of at most 30 digits), got {raw[:40]!r}")
    return int(raw)


@dataclass(frozen=True)
class _Ask:
    """A suggest request, checked: ``strategy`` None is the human instructor."""

    strategy: Strategy | None
    state: int
    seed: int | None
    params: dict[str, float]
    step: int | None = None


def _parse_ask(name: str, state: str | None, seed: str | None, params: dict[str, str | None],
               step: str | None = None) -> _Ask:
    """Check everything but the state's range (that needs the scene); unknown instructor first."""
    strategy = STRATEGIES.get(name)
    if strategy is None and name != HUMAN:
        raise NotFound(f"unknown instructor {name!r}; the instructors are: "
                       f"{', '.join([*STRATEGIES, HUMAN, *CAREGIVERS])}")
    if state is None:
        raise Invalid("state is required: the cell the robot is at, e.g. ?state=4")
    current = _int("state", state)
    learner_step = None if step is None else _int("step", step)
    if learner_step is not None and not 0 <= learner_step <= MAX_STEP:
        raise Invalid(f"step {learner_step} is out of range: steps are 0..{MAX_STEP}")
    if strategy is None:  # a person: no params, and a seed has nothing to repeat
        if any(v is not None for v in params.values()):
            raise Invalid("instructor 'human' takes no parameters")
        return _Ask(None, current, None, {})
    given_seed = None if seed is None else _int("seed", seed)
    if given_seed is not None and not 0 <= given_seed <= MAX_SEED:
        raise Invalid(f"seed {given_seed} is out of range: seeds are 0..2**64-1")
    return _Ask(strategy, current, given_seed, strategy.bind(params), learner_step)


async def _cache(request: Request) -> SceneCache:
    return request.app.state.scenes


async def _console(request: Request) -> Console:
    return request.app.state.console


async def _caregivers(request: Request) -> Caregivers:
    return request.app.state.caregivers


CacheDep = Annotated[SceneCache, Depends(_cache)]
ConsoleDep = Annotated[Console, Depends(_console)]
CaregiversDep = Annotated[Caregivers, Depends(_caregivers)]


def _caregiver_info(name: str, session: str, caregiver) -> CaregiverInfo:
    return CaregiverInfo(instructor=name, kind=caregiver.kind, session=session, steps=caregiver.steps_done,
                         state=caregiver.state, cumulative_reward=caregiver.cumulative,
                         suggestions=caregiver.suggestions, q=caregiver.q.tolist(), tom=caregiver.tom.tolist())


def create_app(settings: InstructorSettings | None = None,
               screen_transport: httpx.AsyncBaseTransport | None = None,
               memory_transport: httpx.AsyncBaseTransport | None = None) -> FastAPI:
    """``screen_transport`` (``memory_transport``) reaches an in-process screen (memory) app instead of its URL."""
    settings = settings or InstructorSettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        trust = load_trust_file(settings.trust_file) if settings.trust_file else None
        async with ScreenClient(settings.screen_url, timeout=settings.screen_timeout,
                                transport=screen_transport) as screen, \
                MemoryClient(settings.memory_url, transport=memory_transport) as memory:
            app.state.scenes = SceneCache(screen, settings.scene_ttl)
            app.state.console = Console()
            app.state.rng = np.random.default_rng(settings.seed)
            app.state.caregivers = Caregivers(settings.caregiver_db, screen, memory, default_trust=trust)
            try:
                yield
            finally:
                await app.state.caregivers.aclose()

    app = FastAPI(
        title="TrustLab instructors",
        summary="Online instructors: reliable, less-reliable, random, mixed, adversarial, human.",
        lifespan=lifespan,
    )
    app.add_middleware(BodyLimitMiddleware, max_bytes=MAX_BODY_BYTES)
    install_error_handlers(app)
    needs_token = require_token()

    @app.get("/healthz")
    async def healthz() -> Health:
        return Health(screen_url=settings.screen_url)

    @app.get("/instructors")
    async def instructors() -> InstructorList:
        return InstructorList(instructors=INSTRUCTORS)

    @app.get("/instructors/{name}/suggest", responses=errors(404, 409, 502, 503, 504),
             openapi_extra={"parameters": SUGGEST_PARAMETERS}, response_model=Suggestion | CaregiverSuggestion)
    async def suggest(name: str, request: Request, scenes: CacheDep, console: ConsoleDep,
                      caregivers: CaregiversDep) -> Suggestion | CaregiverSuggestion:
        query = request.query_params
        if name in CAREGIVERS:
            return await _caregiver_suggestion(name, query, scenes, caregivers)
        seed = query.get("seed", request.headers.get(SEED_HEADER))
        ask = _parse_ask(name, query.get("state"), seed, {k: query.get(k) for k in STRATEGY_PARAMS},
                         query.get("step"))
        layout, view = await scenes.get()
        if not 0 <= ask.state < view.n_cells:
            raise Invalid(f"state {ask.state} is out of range: the scene has cells 0 to {view.n_cells - 1}")
        if ask.strategy is None:
            next_state = await console.ask(ask.state, settings.human_timeout)
        else:
            if ask.seed is None:
                rng = request.app.state.rng
            else:
                rng = advice_rng(ask.seed)
            next_state = ask.strategy.advise(view, rng, ask.params, ask.step)
        return Suggestion(
            instructor=name,
            state=ask.state,
            next_state=next_state,
            seed=ask.seed,
            params=ask.params,
            scene=layout.fingerprint,
        )

    async def _caregiver_suggestion(name: str, query, scenes: SceneCache,
                                    caregivers: Caregivers) -> CaregiverSuggestion:
        session, state = query.get("session"), query.get("state")
        if session is None:
            raise Invalid(f"session is required: the learner session {name} advises, e.g. ?state=4&session=ID")
        if state is None:
            raise Invalid("state is required: the cell the robot is at, e.g. ?state=4")
        current = _int("state", state)
        layout, _ = await scenes.get()
        caregiver = await caregivers.get(name, session)
        next_state, source = caregiver.advise(current)
        return CaregiverSuggestion(instructor=name, state=current, next_state=next_state, seed=None, params={},
                                   scene=layout.fingerprint, session=session, source=source)

    @app.post("/instructors/{name}/sessions", status_code=201, dependencies=needs_token,
              responses=errors(404, 409, 502, 503))
    async def create_caregiver(name: str, body: CaregiverCreate, response: Response, scenes: CacheDep,
                               caregivers: CaregiversDep) -> CaregiverInfo:
        """A caregiver for a learner session: it looks at the learner's initial cell with its own camera.
        The same request again answers 200 with the caregiver made before."""
        caregivers.kind(name)
        _, view = await scenes.get()
        caregiver, made = await caregivers.create(name, body.session, seed=body.seed, state=body.state,
                                                  n_states=view.n_cells, trust=body.trust)
        if not made:
            response.status_code = 200
        return _caregiver_info(name, body.session, caregiver)

    @app.get("/instructors/{name}/sessions/{session}", responses=errors(404, 502, 503))
    async def caregiver_state(name: str, session: str, caregivers: CaregiversDep) -> CaregiverInfo:
        return _caregiver_info(name, session, await caregivers.get(name, session))

    @app.post("/instructors/{name}/sessions/{session}/steps", dependencies=needs_token,
              responses=errors(404, 409, 502, 503))
    async def report_step(name: str, session: str, body: CaregiverReport,
                          caregivers: CaregiversDep) -> CaregiverStepInfo:
        """One learner step (its step record, or the fields below): the caregiver looks at the same cell with
        its own camera and memory, and learns (its Q on its own reward; its theory of mind on the learner's)."""
        record = await caregivers.report(name, session, body)
        return CaregiverStepInfo(**record.as_dict())

    @app.get("/console", response_class=HTMLResponse)
    async def console_page() -> HTMLResponse:
        return HTMLResponse(console_html(settings.screen_url))

    @app.get("/console/pending", responses=errors(502, 503))
    async def pending(scenes: CacheDep, console: ConsoleDep) -> ConsoleState:
        layout, _ = await scenes.get()
        return ConsoleState(
            rows=layout.rows,
            cols=layout.cols,
            pending=[
                PendingQuestion(request=q.request, state=q.state, asked_at=q.asked_at, expires_at=q.expires_at)
                for q in console.pending()
            ],
        )

    @app.post("/console/answer", dependencies=needs_token, responses=errors(404, 502, 503))
    async def answer(body: Answer, scenes: CacheDep, console: ConsoleDep) -> Answered:
        _, view = await scenes.get()
        question = console.answer(body.next_state, view.n_cells, body.request)
        return Answered(request=question.request, state=question.state, next_state=body.next_state)

    return app
