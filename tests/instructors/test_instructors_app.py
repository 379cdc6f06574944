"""The instructor service over real loopback HTTP, against a running screen service."""

import asyncio

import httpx
import pytest
from instructor_scenes import DEFAULT, STORED, rotated_scene
from servers import free_port, refused_url, running_server

from services.common.errors import ServiceError
from services.common.scene import save_scene
from services.instructors.app import create_app
from services.instructors.client import InstructorsClient
from services.instructors.settings import InstructorSettings
from services.screen.app import create_app as create_screen
from services.screen.settings import ScreenSettings

VARIANTS = set(range(20)) - STORED


@pytest.fixture(scope="module")
def url(screen_url):
    settings = InstructorSettings(screen_url=screen_url, scene_ttl=60, human_timeout=30)
    with running_server(create_app(settings)) as base:
        yield base


@pytest.fixture
async def instructors(url):
    async with InstructorsClient(url) as client:
        yield client


@pytest.fixture
async def http(url):
    async with httpx.AsyncClient(base_url=url, timeout=10) as client:
        yield client


def seed_of(seed, state):
    """A distinct seed per (seed, state): seeded advice depends on its seed alone."""
    return None if seed is None else 1000 * seed + state


async def advice(client, name, states=range(20), seeds=(None,), **params):
    return [
        (await client.suggest(name, state, seed=seed_of(seed, state), **params)).next_state
        for state in states
        for seed in seeds
    ]


async def test_health_and_the_list_of_instructors(instructors, screen_url):
    assert await instructors.healthz() == {"status": "ok", "service": "instructors", "screen_url": screen_url}
    listed = {i.name: i for i in await instructors.list()}
    assert list(listed) == ["reliable", "less-reliable", "random", "mixed", "adversarial", "scheduled", "human",
                            "caregiver-tom", "caregiver-trust", "caregiver-base"]
    assert all(i.description for i in listed.values())
    assert "reliability" in listed["mixed"].params and listed["reliable"].params == {}


async def test_the_answer_names_instructor_state_and_scene(http):
    answer = (await http.get("/instructors/reliable/suggest", params={"state": 4})).json()
    assert set(answer) == {"instructor", "state", "next_state", "seed", "params", "scene"}
    assert (answer["instructor"], answer["state"], answer["seed"]) == ("reliable", 4, None)
    assert answer["scene"] == DEFAULT.fingerprint


async def test_reliable_never_suggests_a_non_stored_cell(instructors):
    assert set(await advice(instructors, "reliable", seeds=(None, None, None))) <= STORED
    assert set(await advice(instructors, "reliable", seeds=range(3))) == STORED


async def test_less_reliable_never_suggests_a_stored_cell(instructors):
    assert set(await advice(instructors, "less-reliable", seeds=(None, None, None))) <= VARIANTS
    assert set(await advice(instructors, "less-reliable", seeds=range(6))) == VARIANTS


async def test_random_covers_the_grid(instructors):
    assert set(await advice(instructors, "random", seeds=range(10))) == set(range(20))


async def test_mixed_and_adversarial(instructors):
    assert set(await advice(instructors, "mixed", seeds=range(2), reliability=1.0)) <= STORED
    assert set(await advice(instructors, "mixed", seeds=range(2), reliability=0.0)) <= VARIANTS
    both = set(await advice(instructors, "mixed", seeds=range(3), reliability=0.5))
    assert both & STORED and both & VARIANTS
    assert set(await advice(instructors, "adversarial", seeds=range(2))) == {2, 5, 10, 12, 18}


async def test_scheduled_advice_reads_the_learners_step(instructors):
    swap = {"reliability": 1.0, "reliability_after": 0.0, "after": 250}
    assert set(await advice(instructors, "scheduled", seeds=range(2), step=249, **swap)) <= STORED
    assert set(await advice(instructors, "scheduled", seeds=range(2), step=250, **swap)) <= VARIANTS
    assert set(await advice(instructors, "reliable", seeds=range(2), step=900)) <= STORED  # the others ignore it


async def test_seeded_answers_repeat_and_unseeded_ones_vary(instructors, http):
    first = await advice(instructors, "random", seeds=range(5), states=[3])
    assert await advice(instructors, "random", seeds=range(5), states=[3]) == first
    assert len(set(first)) > 1  # the seed matters
    by_query = (await http.get("/instructors/random/suggest", params={"state": 3, "seed": seed_of(2, 3)})).json()
    by_header = (await http.get("/instructors/random/suggest?state=3", headers={"X-TrustLab-Seed": str(seed_of(2, 3))})).json()
    assert by_query == by_header and by_query["seed"] == seed_of(2, 3) and by_query["next_state"] == first[2]
    mixed = await advice(instructors, "mixed", seeds=[9] * 3, states=[3], reliability=0.3)
    assert len(set(mixed)) == 1
    fresh = await advice(instructors, "random", states=[3] * 30)
    assert len(set(fresh)) > 1


@pytest.mark.parametrize(
    ("path", "headers", "status", "says"),
    [
        ("/instructors/oracle/suggest?state=3", {}, 404, "unknown instructor 'oracle'; the instructors are: reliable"),
        ("/instructors/oracle/suggest?state=x", {}, 404, "unknown instructor"),
        ("/instructors/oracle/suggest", {}, 404, "unknown instructor"),
        ("/instructors/random/suggest", {}, 422, "state is required"),
        ("/instructors/random/suggest?state=x", {}, 422, "state must be an integer"),
        ("/instructors/random/suggest?state=1.5", {}, 422, "state must be an integer"),
        ("/instructors/random/suggest?state=1_0", {}, 422, "state must be an integer"),
        ("/instructors/random/suggest?state=20", {}, 422, "state 20 is out of range: the scene has cells 0 to 19"),
        ("/instructors/random/suggest?state=-1", {}, 422, "state -1 is out of range"),
        (f"/instructors/random/suggest?state={'9' * 5000}", {}, 422, "state must be an integer"),
        ("/instructors/random/suggest?state=1&seed=abc", {}, 422, "seed must be an integer"),
        ("/instructors/random/suggest?state=1&seed=-1", {}, 422, "seed -1 is out of range"),
        ("/instructors/random/suggest?state=1", {"X-TrustLab-Seed": "x"}, 422, "seed must be an integer"),
        ("/instructors/mixed/suggest?state=1&reliability=1.5", {}, 422, "reliability must be within [0, 1]"),
        ("/instructors/mixed/suggest?state=1&reliability=-0.1", {}, 422, "reliability must be within [0, 1]"),
        ("/instructors/mixed/suggest?state=1&reliability=nan", {}, 422, "reliability must be within"),
        ("/instructors/mixed/suggest?state=1&reliability=lots", {}, 422, "reliability must be a number"),
        ("/instructors/reliable/suggest?state=1&reliability=0.5", {}, 422, "takes no parameter 'reliability'"),
        ("/instructors/reliable/suggest?state=1&after=5", {}, 422, "takes no parameter 'after'"),
        ("/instructors/scheduled/suggest?state=1&over=-1", {}, 422, "over must be within [0, 1e+09]"),
        ("/instructors/random/suggest?state=1&step=-2", {}, 422, "step -2 is out of range: steps are 0..1000000000"),
        ("/instructors/random/suggest?state=1&step=x", {}, 422, "step must be an integer"),
        ("/instructors/human/suggest?state=1&reliability=0.5", {}, 422, "'human' takes no parameters"),
    ],
)
async def test_refusals_are_json_with_a_message(http, path, headers, status, says):
    answer = await http.get(path, headers=headers)
    assert answer.status_code == status
    assert says in answer.json()["detail"]


async def test_the_client_raises_service_error(instructors):
    with pytest.raises(ServiceError) as info:
        await instructors.suggest("random", 25)
    assert info.value.status == 422 and "state 25 is out of range" in str(info.value)


async def test_a_custom_scene_changes_the_advice(tmp_path, monkeypatch):
    folder = tmp_path / "scene"
    save_scene(rotated_scene(3), folder)
    moved = {(c + 3) % 20 for c in STORED}
    with running_server(create_screen(ScreenSettings(scene=folder))) as screen:
        monkeypatch.setenv("TRUSTLAB_SCREEN_URL", screen)  # found as every client finds it
        with running_server(create_app()) as url:
            async with InstructorsClient(url) as client:
                answers = [await client.suggest("reliable", 0, seed=s) for s in range(40)]
    assert {a.next_state for a in answers} == moved
    assert {a.scene for a in answers} == {rotated_scene(3).fingerprint}


async def test_a_scene_changed_under_a_running_service_changes_its_advice(tmp_path):
    """The screen restarts with another scene on the same port: the ETag check notices."""
    folder = tmp_path / "scene"
    save_scene(rotated_scene(1), folder)
    port = free_port()
    settings = InstructorSettings(screen_url=f"http://127.0.0.1:{port}", scene_ttl=0)
    with running_server(create_app(settings)) as url:
        async with InstructorsClient(url) as client:
            with running_server(create_screen(ScreenSettings()), port=port):
                before = set(await advice(client, "reliable", seeds=range(2)))
            with pytest.raises(ServiceError) as info:  # the screen is down in between
                await client.suggest("reliable", 0)
            with running_server(create_screen(ScreenSettings(scene=folder)), port=port):
                after = set(await advice(client, "reliable", seeds=range(2)))
    assert before == STORED
    assert after == {(c + 1) % 20 for c in STORED}
    assert info.value.status == 503 and "screen service" in str(info.value) and "unreachable" in str(info.value)


async def test_an_unreachable_screen_is_503_not_500():
    with refused_url() as down, running_server(create_app(InstructorSettings(screen_url=down))) as url:
        async with httpx.AsyncClient(base_url=url, timeout=10) as http:
            answer = await http.get("/instructors/reliable/suggest", params={"state": 1})
            pending = await http.get("/console/pending")
    assert answer.status_code == 503 and "unreachable" in answer.json()["detail"]
    assert pending.status_code == 503


async def waiting_question(client, state):
    """The console's question for ``state``, once the robot's request has arrived."""
    for _ in range(500):
        questions = [q for q in (await client.pending()).pending if q.state == state]
        if questions:
            return questions[0]
        await asyncio.sleep(0.01)
    raise AssertionError(f"no question for state {state} reached the console")


async def test_the_human_instructor_answers_with_the_click(instructors, http):
    asked = asyncio.create_task(instructors.suggest("human", 4, seed=3, timeout=30))
    question = await waiting_question(instructors, 4)
    assert question.expires_at > question.asked_at
    answered = await instructors.answer(11, request=question.request)
    assert (answered.request, answered.state, answered.next_state) == (question.request, 4, 11)
    suggestion = await asked
    assert (suggestion.instructor, suggestion.state, suggestion.next_state, suggestion.seed) == ("human", 4, 11, None)
    assert (await instructors.pending()).pending == []
    again = await http.post("/console/answer", json={"request": question.request, "next_state": 2})
    assert again.status_code == 404 and f"no request {question.request} is waiting" in again.json()["detail"]


async def test_the_oldest_question_gets_an_answer_without_a_request_id(instructors):
    asked = asyncio.create_task(instructors.suggest("human", 6, timeout=30))
    await waiting_question(instructors, 6)
    assert (await instructors.answer(0)).state == 6
    assert (await asked).next_state == 0


@pytest.mark.parametrize(
    ("body", "status", "says"),
    [
        ({"next_state": 3}, 404, "no one is waiting for advice"),
        ({"next_state": 20}, 422, "next_state 20 is out of range"),
        ({"next_state": "x"}, 422, "next_state: Input should be a valid integer"),
        ({}, 422, "next_state: Field required"),
    ],
)
async def test_console_refusals(http, body, status, says):
    answer = await http.post("/console/answer", json=body)
    assert answer.status_code == status and says in answer.json()["detail"]


async def test_no_click_in_time_is_504_with_a_message(screen_url):
    settings = InstructorSettings(screen_url=screen_url, human_timeout=0.2)
    with running_server(create_app(settings)) as url:
        async with InstructorsClient(url) as client:
            with pytest.raises(ServiceError) as info:
                await client.suggest("human", 2)
            assert (await client.pending()).pending == []
    assert info.value.status == 504
    assert "no one answered in the human console within 0.2 s" in str(info.value)


async def test_the_console_page(http, screen_url):
    page = await http.get("/console")
    assert page.headers["content-type"].startswith("text/html")
    assert "Human instructor" in page.text and f'"{screen_url}"' in page.text
    assert 'fetch("console/pending"' in page.text and '"console/answer"' in page.text
