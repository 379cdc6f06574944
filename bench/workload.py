"""What the benchmarks share: the requests they send (what the robot's memory is asked on a
learning step) and a free loopback port for the services they start."""

from __future__ import annotations

import socket

import numpy as np

from clients.pepper.camera import CameraModel
from domain.imaging import PNM_TYPES, encode_pnm
from services.common.scene import default_scene
from services.memory.preprocess import pattern_vectors


def recall_workload(rng: np.random.Generator, *, bodies: int = 64, images: int = 32) -> tuple[list[dict], list[bytes]]:
    """JSON /recall bodies (the stored patterns with 20% of their bits flipped) and gray camera
    images of the scene's cells as raw PGM (as the agent sends them to /recall/image)."""
    scene = default_scene()
    _, vectors = pattern_vectors(scene)
    out = []
    for k in range(bodies):
        v = vectors[k % len(vectors)].copy()
        v[rng.random(v.shape[0]) < 0.2] *= -1
        out.append({"pattern": v.tolist(), "seed": k})
    camera = CameraModel()
    return out, [encode_pnm(camera.film(scene.images[k % scene.n_cells], rng)) for k in range(images)]


#: the media type of :func:`recall_workload`'s images
IMAGE_TYPE = PNM_TYPES[b"P5"]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
