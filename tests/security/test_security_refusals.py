"""The refusals of DESIGN over real loopback HTTP, for every service: 404/413/415/422, JSON.

Also: bodies are limited before they are read whole (a declared ``Content-Length`` over
the limit is refused before any body byte is sent; a chunked body without one is refused
while it is still coming); JSON nested thousands deep is a 422, not a RecursionError;
images declaring a huge canvas are refused (413) from their header, before decoding.
"""

from __future__ import annotations

import base64
import json
import socket
import struct
import zlib

import httpx
import pytest
from servers import loopback_system

#: each service's body limit (its settings' defaults)
LIMITS = {"memory": 16 * 1024 * 1024, "screen": 4096, "instructors": 64 * 1024, "agent": 1024 * 1024}
#: a JSON route of each service
JSON_ROUTES = {"memory": "/recall", "screen": "/command", "instructors": "/console/answer", "agent": "/sessions"}


@pytest.fixture(scope="module")
def urls(tmp_path_factory):
    with loopback_system(db=tmp_path_factory.mktemp("agent") / "agent.sqlite") as urls:
        yield urls


def png_declaring(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk + struct.pack(">I", zlib.crc32(chunk))


def jpeg_declaring(width: int, height: int) -> bytes:
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 17, 8, height, width, 3) + b"\x01\x22\x00\x02\x11\x01\x03\x11\x01"
    return b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00" + sof + b"\x00" * 64


BOMBS = {"png": (png_declaring(60_000, 60_000), "image/png"), "jpeg": (jpeg_declaring(60_000, 60_000), "image/jpeg"),
         "pgm": (b"P5\n60000 60000\n255\n" + b"\x00" * 64, "image/x-portable-graymap")}


REFUSALS = [
    ("memory", "POST", "/recall", {"json": {}}, 422, "exactly one of 'pattern' or 'image_png_b64'"),
    ("memory", "POST", "/recall", {"json": {"pattern": [1] * 10}}, 422, "pattern has 10 values"),
    ("memory", "POST", "/recall/image", {"content": b"abc", "headers": {"content-type": "text/plain"}}, 415,
     "send the image as one of image/png, image/jpeg, image/x-portable-graymap"),
    ("memory", "POST", "/recall/image", {"content": b"GIF89a....", "headers": {"content-type": "image/png"}}, 415,
     "not a PNG, JPEG or PNM"),
    ("memory", "POST", "/recall/image", {"content": b"P5\n640 480\n255\n" + b"\x80" * 1000,
                                         "headers": {"content-type": "image/x-portable-graymap"}}, 422,
     "truncated: 1000 of 307200 pixel bytes"),
    ("memory", "POST", "/recall/image", {"content": b"P6\n64 x\n255\n" + b"\x80" * 100,
                                         "headers": {"content-type": "image/x-portable-pixmap"}}, 422,
     "header is truncated or malformed"),
    *[("memory", "POST", "/recall/image", {"content": data, "headers": {"content-type": media}}, 413,
       "image too large: 60000x60000") for data, media in BOMBS.values()],
    *[("memory", "POST", "/recall", {"json": {"image_png_b64": base64.b64encode(data).decode()}}, 413,
       "image too large: 60000x60000") for data, _ in BOMBS.values()],
    ("memory", "PUT", "/memories", {"json": {"patterns": []}}, 422, "patterns"),
    ("memory", "GET", "/no-such-route", {}, 404, "Not Found"),
    ("screen", "GET", "/cells/25.png", {}, 404, "no cell 25"),
    ("screen", "POST", "/open/25", {}, 422, "there is no cell 25"),
    ("screen", "POST", "/open/x", {}, 422, "cell"),
    ("screen", "POST", "/command", {"json": {"text": "Open twenty"}}, 422, "Open"),
    ("screen", "POST", "/monitors/bad name!/command", {"json": {"text": "Open 3"}}, 422, "monitor"),
    ("instructors", "GET", "/instructors/nobody/suggest?state=1", {}, 404, "unknown instructor 'nobody'"),
    ("instructors", "GET", "/instructors/reliable/suggest?state=x", {}, 422, "state must be an integer"),
    ("instructors", "GET", "/instructors/reliable/suggest?state=99", {}, 422, "state 99 is out of range"),
    ("instructors", "POST", "/console/answer", {"json": {"next_state": 3}}, 404, "no one is waiting"),
    ("agent", "GET", "/sessions/nope", {}, 404, "no session 'nope'"),
    ("agent", "POST", "/sessions/nope/resume", {}, 404, "no session 'nope'"),
    ("agent", "GET", "/experiments/nope", {}, 404, "no experiment 'nope'"),
    ("agent", "POST", "/sessions/nope/cancel", {}, 404, "no session 'nope'"),
    ("agent", "POST", "/experiments/nope/cancel", {}, 404, "no experiment 'nope'"),
    ("agent", "GET", "/sessions?status=stuck", {}, 422, "status"),
    ("agent", "POST", "/experiments", {"json": {"runs": 1000, "iterations": 1_000_000}}, 413,
     "at most 5,000,000 in one request (TRUSTLAB_AGENT_MAX_STEPS)"),
    ("agent", "POST", "/sessions", {"json": {"iterations": 0}}, 422, "iterations"),
    ("agent", "POST", "/sessions", {"json": {"instructor": "reliable", "gamma": False}}, 422, "gamma"),
    ("agent", "POST", "/sessions", {"content": b"{not json", "headers": {"content-type": "application/json"}}, 422,
     "JSON"),
]


@pytest.mark.parametrize("service, method, path, kwargs, status, fragment", REFUSALS,
                         ids=[f"{r[0]} {r[1]} {r[2][:30]} {r[4]}" for r in REFUSALS])
def test_refusals_are_the_designed_status_with_a_json_message(urls, service, method, path, kwargs, status, fragment):
    r = httpx.request(method, urls[service] + path, timeout=30, **kwargs)
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == "application/json"
    assert fragment in r.json()["detail"], r.json()
    assert httpx.get(urls[service] + "/healthz").status_code == 200


def raw_request(url: str, head: str, chunks: list[bytes] = ()) -> tuple[int, dict]:
    """Send a request's head and ``chunks`` of a chunked body, never its end; return the answer.

    A server that waited for the whole body would never answer: the socket times out
    and the test fails (the timeout guards against a hang; it measures nothing).
    """
    host, port = httpx.URL(url).host, httpx.URL(url).port
    with socket.create_connection((host, port), timeout=30) as s:
        s.sendall(head.encode() + b"\r\n")
        for chunk in chunks:
            s.sendall(b"%x\r\n%s\r\n" % (len(chunk), chunk))
        answer = b""
        while b"\r\n\r\n" not in answer:
            answer += s.recv(65536)
        head_bytes, _, body = answer.partition(b"\r\n\r\n")
        length = int(next(line.split(b":")[1] for line in head_bytes.split(b"\r\n")
                          if line.lower().startswith(b"content-length")))
        while len(body) < length:
            body += s.recv(65536)
    return int(head_bytes.split()[1]), json.loads(body)


@pytest.mark.parametrize("service", LIMITS)
def test_a_declared_length_over_the_limit_is_refused_before_the_body(urls, service):
    head = (f"POST {JSON_ROUTES[service]} HTTP/1.1\r\nHost: test\r\nContent-Type: application/json\r\n"
            f"Content-Length: {10 ** 12}\r\n")
    status, body = raw_request(urls[service], head)
    assert status == 413 and f"({10 ** 12} bytes; limit {LIMITS[service]})" in body["detail"]


@pytest.mark.parametrize("service", LIMITS)
def test_a_chunked_body_is_refused_as_it_passes_the_limit(urls, service):
    head = (f"POST {JSON_ROUTES[service]} HTTP/1.1\r\nHost: test\r\nContent-Type: application/json\r\n"
            "Transfer-Encoding: chunked\r\n")
    chunk = b" " * min(LIMITS[service], 1024 * 1024)
    status, body = raw_request(urls[service], head, [chunk] * (LIMITS[service] // len(chunk) + 1))
    assert status == 413 and f"limit {LIMITS[service]})" in body["detail"], body
    assert httpx.get(urls[service] + "/healthz").status_code == 200


@pytest.mark.parametrize("service, path", [*JSON_ROUTES.items(), ("memory", "/memories"), ("agent", "/experiments")])
def test_json_nested_thousands_deep_is_a_422(urls, service, path):
    body = "[" * 2000 + "]" * 2000
    method = "PUT" if path == "/memories" else "POST"
    r = httpx.request(method, urls[service] + path, content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and "nested too deeply" in r.json()["detail"], r.text
    assert httpx.get(urls[service] + "/healthz").status_code == 200
