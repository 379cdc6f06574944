"""One local Ray instance for the sweep tests that run trials (started on first use, shut down after
the last of them: a later test that joins a Ray cluster must not find this one initialized)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="package")
def local_ray():
    import ray

    from trustlab.sweep.runner import OBJECT_STORE_BYTES

    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=OBJECT_STORE_BYTES, log_to_driver=False)
    yield ray
    ray.shutdown()
