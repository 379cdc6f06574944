"""One trial outside Ray: the core (the sweep's default) and the in-process apps give one summary."""

from __future__ import annotations

import asyncio

import pytest

from services.memory.settings import DEFAULT_PERCEPTION
from trustlab.sweep.config import resolve
from trustlab.sweep.trial import DEFAULT_TRANSPORT, TRANSPORTS, run_experiment


def test_a_trial_on_the_core_is_the_trial_over_the_apps(tmp_path):
    assert DEFAULT_TRANSPORT == "core"
    trial = resolve({"runs": 1, "iterations": 30, "seed": 4, "epsilon": 0.2})
    summaries = {t: asyncio.run(run_experiment(trial, tmp_path / f"{t}.sqlite", t)) for t in TRANSPORTS}
    core, apps = summaries["core"], summaries["inprocess"]
    assert core["trusted"] == apps["trusted"]
    for name, stats in apps["instructors"].items():
        assert core["instructors"][name]["final_rewards"] == stats["final_rewards"]
        assert core["instructors"][name]["interactions"] == stats["interactions"]


def test_an_unknown_transport_is_refused(tmp_path):
    with pytest.raises(ValueError, match="transport must be one of core, inprocess"):
        asyncio.run(run_experiment(resolve({"runs": 1, "iterations": 1}), tmp_path / "x.sqlite", "carrier-pigeon"))


def test_a_trials_perception_reaches_its_memory_on_either_transport(tmp_path):
    plain = resolve({"runs": 1, "iterations": 6, "seed": 2, "instructors": ["reliable", "random"]})
    study = resolve({**plain.params, "perception": "study"})
    assert "perception" not in plain.params and plain.id != study.id
    for transport in TRANSPORTS:
        summary = asyncio.run(run_experiment(study, tmp_path / f"{transport}.sqlite", transport))
        assert summary["perception"]["profile"] == "study" and summary["perception"]["order"] == 2, transport
    default = asyncio.run(run_experiment(plain, tmp_path / "plain.sqlite"))
    assert default["perception"]["profile"] == DEFAULT_PERCEPTION
