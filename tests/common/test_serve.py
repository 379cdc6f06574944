"""`trustlab serve NAME` as each service process runs it."""

import pytest
from probes import run_python

SERVED = """
import sys, cv2, uvicorn
from services.common import serve

def run(app, **kwargs):  # what the service would serve, instead of serving it
    print(type(app).__name__, kwargs["port"], cv2.getNumThreads())

uvicorn.run = run
serve.serve(sys.argv[1])
"""


@pytest.mark.parametrize("name, port", [("memory", 8001), ("instructors", 8002), ("screen", 8003), ("agent", 8004)])
def test_a_served_service_runs_opencv_on_one_thread(name, port):
    # its event loop is one core's work: OpenCV's threads would contend with the other services
    assert run_python(SERVED, name).split() == ["FastAPI", str(port), "1"]
