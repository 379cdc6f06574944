"""Perception profiles: the study's preprocessing and energy rule as the service runs them,
and ``clean`` exactly today's pipeline."""

import os
import subprocess
import sys
import time
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from servers import free_port, inprocess_client
from typer.testing import CliRunner

from domain.errors import Invalid
from domain.imaging import encode_png
from services.common.scene import default_scene
from services.memory import preprocess
from services.memory.app import create_app
from services.memory.bank import MemoryBank
from services.memory.hopfield import HopfieldMemory
from services.memory.preprocess import Preprocessing, pattern_vectors, to_bipolar
from services.memory.settings import PERCEPTIONS, MemorySettings
from trustlab.cli import app as cli

ROOT = Path(__file__).resolve().parents[2]
STUDY = Preprocessing(threshold=125, resize="linear", crop=(232, 452, 238, 464))


@pytest.fixture(autouse=True)
def _no_memory_env(monkeypatch):
    for var in list(os.environ):
        if var.startswith("TRUSTLAB_MEMORY_"):
            monkeypatch.delenv(var)


def camera_frame(rng):
    """A 640x480 gray frame: a dark room, a light screen where the study's crop looks, grains."""
    frame = np.full((480, 640), 35, np.uint8)
    frame[200:480, 200:500] = 200
    frame[280:400, 300:400] = 20  # the icon
    grains = rng.random(frame.shape) < 0.05
    frame[grains] = rng.integers(0, 256, int(grains.sum()))
    return frame


def test_study_preprocessing_is_the_study_code():
    """Gray, rows 232:452 and columns 238:464, cv2.resize to 32x32 (INTER_LINEAR),
    pixels > 125 -> -1, the rest -> +1."""
    rng = np.random.default_rng(0)
    for _ in range(3):
        frame = camera_frame(rng)
        small = cv2.resize(frame[232:452, 238:464], (32, 32))
        expected = np.where(small > 125, -1, 1).astype(np.int8).ravel()
        assert np.array_equal(to_bipolar(frame, STUDY), expected)
        bgr = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        assert np.array_equal(to_bipolar(bgr, STUDY), expected)


def test_each_part_on_its_own():
    rng = np.random.default_rng(1)
    frame = camera_frame(rng)
    found = to_bipolar(frame)
    assert not np.array_equal(to_bipolar(frame, Preprocessing(resize="linear")), found)
    assert not np.array_equal(to_bipolar(frame, Preprocessing(threshold=30)), found)
    fixed = to_bipolar(frame, Preprocessing(crop=(232, 452, 238, 464)))
    small = cv2.resize(frame[232:452, 238:464], (32, 32), interpolation=cv2.INTER_AREA)
    level, _ = cv2.threshold(small, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    assert np.array_equal(fixed, np.where(small.ravel() > level, -1, 1))


@pytest.mark.parametrize("kwargs,words", [
    ({"crop": (10, 5, 0, 4)}, "crop needs"), ({"crop": (1, 2, 3)}, "four integers"),
    ({"resize": "cubic"}, "resize must be one of area, linear")])
def test_bad_parts_are_refused(kwargs, words):
    with pytest.raises(Invalid, match=words):
        Preprocessing(**kwargs)


def test_a_fixed_crop_scales_to_the_image_and_one_outside_it_is_refused_with_its_size():
    # given in 640x480, the study's crop takes the same part of a 320x240 (Nao) image
    big = np.random.default_rng(0).integers(0, 256, (480, 640), dtype=np.uint8)
    small = cv2.resize(big, (320, 240), interpolation=cv2.INTER_AREA)
    assert np.array_equal(preprocess._crop(small, STUDY.crop), small[116:226, 119:232])
    assert np.array_equal(preprocess._crop(big, STUDY.crop), big[232:452, 238:464])
    assert to_bipolar(small, STUDY).shape == (1024,)
    with pytest.raises(Invalid, match="do not fit in the 640x480 image"):
        to_bipolar(big, Preprocessing(threshold=125, resize="linear", crop=(400, 500, 0, 10)))


def test_clean_is_todays_pipeline_exactly():
    bank = MemoryBank.from_settings(default_scene(), MemorySettings(perception="clean"))
    assert bank.prep == Preprocessing() and bank.memory.order == 3 and bank.memory.energy == "flips"
    assert bank.perception == "clean"
    names, vectors = pattern_vectors(default_scene())
    assert np.array_equal(bank.memory.patterns, vectors)


def test_study_bank_keeps_stored_patterns_whole():
    scene = default_scene()
    bank = MemoryBank.from_settings(scene, MemorySettings(perception="study"))
    assert bank.prep == STUDY and bank.memory.order == 2 and bank.memory.energy == "study"
    assert bank.memory.window == PERCEPTIONS["study"].pipeline.energy_window  # the calibrated U
    whole = Preprocessing(threshold=125, resize="linear")
    for name, stored in zip(bank.memory.names, bank.memory.patterns):
        assert np.array_equal(stored, to_bipolar(scene.memory[name], whole))


async def test_the_service_runs_and_reports_the_study_profile():
    settings = MemorySettings(perception="study", energy_window=300)
    scene = default_scene()
    names, vectors = pattern_vectors(scene, STUDY)
    reference = HopfieldMemory(vectors, order=2, energy="study", window=300)
    async with inprocess_client(create_app(settings)) as http:
        health = (await http.get("/healthz")).json()
        assert (health["perception"], health["order"], health["energy"]) == ("study", 2, "study")
        info = (await http.get("/memories")).json()
        assert (info["perception"], info["order"], info["energy"]) == ("study", 2, "study")
        rng = np.random.default_rng(5)
        for q, v in enumerate(vectors):
            noisy = v.copy()
            noisy[rng.random(1024) < 0.1] *= -1
            answer = (await http.post("/recall", json={"pattern": noisy.tolist(), "seed": q})).json()
            expected = reference.recall(noisy, seed=q)
            assert (answer["energy"], answer["sweeps"], answer["converged"]) == (
                expected.energy, expected.sweeps, expected.converged)
        frame = camera_frame(rng)
        answer = (await http.post("/recall/image", content=encode_png(frame),
                                  headers={"content-type": "image/png"}, params={"seed": 2})).json()
        assert answer["energy"] == reference.recall(to_bipolar(frame, STUDY), seed=2).energy
        # a new stored set keeps the profile
        body = {"patterns": [{"name": n, "pattern": v.tolist()} for n, v in zip(names[:3], vectors[:3])]}
        after = (await http.put("/memories", json=body)).json()
        assert (after["perception"], after["order"], after["energy"]) == ("study", 2, "study")


def test_serve_memory_perception_flag_runs_the_profile():
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env["PYTHONPATH"] = str(ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "trustlab.cli", "serve", "memory", "--port", str(port),
                             "--perception", "study", "--log-level", "warning"],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                health = httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=2).json()
                break
            except httpx.HTTPError:
                assert proc.poll() is None, proc.stdout.read().decode()
                assert time.monotonic() < deadline, "memory service did not answer"
                time.sleep(0.3)
        assert (health["perception"], health["order"], health["energy"]) == ("study", 2, "study")
    finally:
        proc.terminate()
        proc.wait(timeout=15)


def test_perception_flag_is_the_memory_services():
    result = CliRunner().invoke(cli, ["serve", "screen", "--perception", "study"])
    assert result.exit_code == 2 and "memory service" in result.output
    result = CliRunner().invoke(cli, ["serve", "memory", "--perception", "noisy"])
    assert result.exit_code == 2 and "must be one of clean, study, not 'noisy'" in result.output
