"""The memory-energy service over real loopback HTTP and in-process."""

import base64

import httpx
import numpy as np
import pytest
from servers import inprocess_client, running_server

from domain.imaging import encode_png
from services.common.errors import ServiceError
from services.common.scene import default_scene
from services.memory.app import create_app
from services.memory.client import MemoryClient
from services.memory.preprocess import pattern_vectors
from services.memory.settings import MemorySettings


@pytest.fixture(scope="module")
def server():
    with running_server(create_app(MemorySettings(perception="clean", max_body_bytes=2 * 1024 * 1024))) as url:
        yield url


@pytest.fixture(scope="module")
def http(server):
    with httpx.Client(base_url=server, timeout=10) as client:
        yield client


@pytest.fixture(scope="module")
def stored():
    return pattern_vectors(default_scene())


def test_health_and_memories(http, stored):
    assert http.get("/healthz").json()["status"] == "ok"
    info = http.get("/memories").json()
    names, vectors = stored
    assert info["names"] == names and info["n"] == 1024 and info["order"] == 3 and info["count"] == 5
    assert all(p["fixed_point"] for p in info["patterns"]), info
    assert info["warnings"] == []


def test_recall_of_stored_and_noisy_patterns(http, stored):
    names, vectors = stored
    rng = np.random.default_rng(0)
    for name, v in zip(names, vectors):
        answer = http.post("/recall", json={"pattern": v.tolist()}).json()
        assert answer | {"overlap": 1.0} == {
            "energy": 0, "sweeps": 1, "converged": True, "recalled": name, "relation": "stored",
            "overlap": 1.0, "nearest": name, "changed_bits": 0, "n": 1024}
        noisy = v.copy()
        flipped = rng.choice(1024, size=150, replace=False)
        noisy[flipped] *= -1
        answer = http.post("/recall", json={"pattern": noisy.tolist(), "seed": 3}).json()
        assert answer["recalled"] == name and answer["energy"] == answer["changed_bits"] == 150


def test_recall_image_costs_more_for_variants(http):
    scene = default_scene()
    energies = {}
    for cell in scene.cells:
        png = encode_png(scene.images[cell.id])
        a = http.post("/recall/image", content=png, headers={"content-type": "image/png"}).json()
        b = http.post("/recall", json={"image_png_b64": base64.b64encode(png).decode()}).json()
        assert a == b
        energies[cell.id] = a["energy"]
    clean = [energies[i] for i in scene.stored_cells()]
    variants = [energies[i] for i in scene.variant_cells()]
    occluded = [energies[c.id] for c in scene.cells if c.kind == "occluded"]
    assert max(clean) == 0 and min(variants) >= 0
    # the white boxes always cost; pixel noise may not once the image is area-averaged
    assert min(occluded) > 0 and len(set(variants)) > 5


@pytest.mark.parametrize("body,status,fragment", [
    ({"pattern": [1] * 1023}, 422, "pattern has 1023 values; the memory holds patterns of 1024 (32x32)"),
    ({"pattern": [0] * 1024}, 422, "+1 and -1"),
    ({"pattern": [1] * 1024, "image_png_b64": "aGk="}, 422, "exactly one"),
    ({}, 422, "exactly one"),
    ({"image_png_b64": "not base64!!"}, 422, "base64"),
    ({"image_png_b64": base64.b64encode(b"hello").decode()}, 415, "PNG"),
    ({"pattern": "ones"}, 422, "pattern"),
])
def test_bad_recall_requests_are_refused_with_a_message(http, body, status, fragment):
    r = http.post("/recall", json=body)
    assert r.status_code == status, r.text
    assert fragment.lower() in r.json()["detail"].lower()
    assert http.get("/healthz").status_code == 200


def test_image_endpoint_refusals(http):
    r = http.post("/recall/image", content=b"abc", headers={"content-type": "text/plain"})
    assert r.status_code == 415 and "image/png" in r.json()["detail"]
    r = http.post("/recall/image", content=b"", headers={"content-type": "image/png"})
    assert r.status_code == 422 and "empty" in r.json()["detail"]
    r = http.post("/recall/image", content=b"\x89PNG\r\n\x1a\n garbage", headers={"content-type": "image/png"})
    assert r.status_code in (413, 422) and r.json()["detail"]
    r = http.post("/recall/image", content=b"\0" * (3 * 1024 * 1024), headers={"content-type": "image/png"})
    assert r.status_code == 413 and "too large" in r.json()["detail"]
    assert http.get("/healthz").status_code == 200


async def test_put_memories_in_process(stored):
    names, vectors = stored
    app = create_app()
    async with inprocess_client(app) as http:
        client = MemoryClient("http://inprocess", http=http)
        assert (await client.memories()).count == 5
        r = await http.put("/memories", json={"patterns": [
            {"name": n, "pattern": v.tolist()} for n, v in zip(names[:2], vectors[:2])], "order": 2})
        assert r.status_code == 200 and r.json()["count"] == 2 and r.json()["order"] == 2
        answer = await client.recall_pattern(vectors[1])
        assert answer.recalled == names[1] and answer.energy == 0
        r = await http.put("/memories", json={"patterns": [
            {"name": "a", "pattern": [1, -1]}, {"name": "b", "pattern": [1, -1, 1]}]})
        assert r.status_code == 422 and "same length" in r.json()["detail"]
        with pytest.raises(ServiceError) as err:
            await client.recall_pattern(vectors[0][:10])
        assert err.value.status == 422


async def test_order_two_cannot_hold_correlated_patterns_and_says_so():
    """Patterns sharing most of their bits (like icons on a white page) under order 2 are not
    fixed points; the service reports it per pattern and warns, while order 3 holds them."""
    # like black icons on a white page: all light but for a dark region of its own (13% of
    # the units each), so any two agree on ~74% of their units (overlap ~490 of 1024)
    regions = np.random.default_rng(21).permutation(1024)[: 5 * 133].reshape(5, 133)
    patterns = []
    for region in regions:
        p = np.full(1024, -1, dtype=np.int8)
        p[region] = 1
        patterns.append(p)
    body = {"patterns": [{"name": f"p{i}", "pattern": p.tolist()} for i, p in enumerate(patterns)]}
    async with inprocess_client(create_app()) as http:
        order2 = (await http.put("/memories", json=body | {"order": 2})).json()
        order3 = (await http.put("/memories", json=body | {"order": 3})).json()
    assert max(p["max_overlap"] for p in order2["patterns"]) > 400
    assert not all(p["fixed_point"] for p in order2["patterns"])
    assert any("not a fixed point under order 2" in w for w in order2["warnings"])
    assert all(p["fixed_point"] for p in order3["patterns"]) and order3["warnings"] == []
