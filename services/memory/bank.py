"""The memory bank: stored patterns + preprocessing, answering recalls (no HTTP here)."""

from __future__ import annotations

import base64
import binascii
import logging
from dataclasses import replace

import numpy as np

from domain.errors import Invalid
from domain.imaging import decode_image
from domain.perception import DEFAULT_PERCEPTION
from services.common.scene import Scene

from .hopfield import DEFAULT_WINDOW, HopfieldMemory, PatternError
from .preprocess import Preprocessing, pattern_vectors, to_bipolar
from .schemas import MemoriesInfo, PerceptionInfo, RecallResponse, StoredPattern
from .settings import MemorySettings

log = logging.getLogger("trustlab.memory")


def decode_b64(data: str, what: str) -> bytes:
    try:
        return base64.b64decode(data, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise Invalid(f"{what} is not valid base64: {exc}") from exc


class MemoryBank:
    """``perception`` names the profile the preprocessing and energy rule came from (reported
    by GET /memories); the parts themselves are ``prep``, ``order``, ``energy``, ``window``."""

    def __init__(self, names: list[str], patterns: np.ndarray, *, order: int,
                 prep: Preprocessing, max_sweeps: int, energy: str = "flips",
                 window: int = DEFAULT_WINDOW, perception: str = DEFAULT_PERCEPTION) -> None:
        if len(set(names)) != len(names):
            raise PatternError("stored pattern names must be unique")
        self.memory = HopfieldMemory(patterns, order=order, names=names, energy=energy, window=window)
        self.prep = prep
        self.max_sweeps = max_sweeps
        self.perception = perception
        self.info = self._describe()
        # under the study's order 2, stored icons that are no fixed points are what its robot had
        level = logging.INFO if energy == "study" else logging.WARNING
        for warning in self.info.warnings:
            log.log(level, warning)

    @classmethod
    def from_scene(cls, scene: Scene, *, prep: Preprocessing, **options) -> MemoryBank:
        names, vectors = pattern_vectors(scene, prep)
        return cls(names, vectors, prep=prep, **options)

    @classmethod
    def from_settings(cls, scene: Scene, settings: MemorySettings) -> MemoryBank:
        """The bank the settings describe: their perception (the profile with its overrides)."""
        parts = settings.resolved()
        prep = Preprocessing(
            threshold=None if parts.threshold == "otsu" else parts.threshold,
            region=settings.region, locate=settings.locate, resize=parts.resize,
            crop=(*settings.crop_rows, *settings.crop_cols) if parts.crop == "fixed" else None)
        return cls.from_scene(scene, prep=prep, order=parts.order, energy=parts.energy,
                              window=parts.energy_window, max_sweeps=settings.max_sweeps,
                              perception=settings.perception)

    def options(self) -> dict:
        """This bank's settings, to build another one the same way (PUT /memories)."""
        mem = self.memory
        return {"order": mem.order, "prep": self.prep, "max_sweeps": self.max_sweeps,
                "energy": mem.energy, "window": mem.window, "perception": self.perception}

    def warm_up(self) -> None:
        """Load the compiled kernels (the recall's, and the screen search's unless a fixed crop
        stands in for it) now, not in the first recalls (docs/performance.md, "Kernels loaded at
        start-up")."""
        camera = np.full((480, 640), 40, np.uint8)
        camera[120:360, 160:480] = 220  # a bright screen in a dark room
        to_bipolar(camera, self.prep)
        self.recall(self.memory.patterns[0].copy())  # writable, as a perceived vector is

    def vector_from_image(self, data: bytes) -> np.ndarray:
        # decoded straight to gray: the preprocessing's first step, and cheaper for JPEG
        return to_bipolar(decode_image(data, grayscale=True), self.prep)

    def pattern_from_image(self, data: bytes) -> np.ndarray:
        """A stored pattern's image: an image of the pattern itself, never cropped as a camera frame is."""
        return to_bipolar(decode_image(data, grayscale=True), replace(self.prep, crop=None))

    def recall(self, vector, *, seed: int = 0, max_sweeps: int | None = None) -> RecallResponse:
        start = np.asarray(vector)
        if start.ndim != 1 or start.shape[0] != self.memory.n:
            side = int(round(self.memory.n ** 0.5))
            shape = f" ({side}x{side})" if side * side == self.memory.n else ""
            raise PatternError(f"pattern has {start.size} values; the memory holds patterns of "
                               f"{self.memory.n}{shape}")
        result = self.memory.recall(start, seed=seed, max_sweeps=max_sweeps or self.max_sweeps)
        relation, recalled, overlap, nearest = result.relation(self.memory.names)
        return RecallResponse(
            energy=result.energy, sweeps=result.sweeps, converged=result.converged,
            recalled=recalled, relation=relation, overlap=overlap, nearest=nearest,
            changed_bits=int(np.count_nonzero(result.state != start)), n=self.memory.n,
        )

    def recall_image(self, data: bytes, *, seed: int = 0, max_sweeps: int | None = None) -> RecallResponse:
        return self.recall(self.vector_from_image(data), seed=seed, max_sweeps=max_sweeps)

    def pipeline(self) -> PerceptionInfo:
        """The perception that runs, part by part (what a report names)."""
        mem, prep = self.memory, self.prep
        return PerceptionInfo(
            profile=self.perception, crop="screen" if prep.crop is None else "fixed", resize=prep.resize,
            threshold="otsu" if prep.threshold is None else prep.threshold, order=mem.order, energy=mem.energy,
            window=mem.window if mem.energy == "study" else None)

    def _describe(self) -> MemoriesInfo:
        mem = self.memory
        fixed = mem.fixed_points()
        m = np.abs(mem.overlap_matrix())
        np.fill_diagonal(m, -1)
        patterns, warnings = [], []
        for q, name in enumerate(mem.names):
            other = int(np.argmax(m[q])) if mem.count > 1 else None
            patterns.append(StoredPattern(
                name=name, fixed_point=bool(fixed[q]),
                max_overlap=int(m[q, other]) if other is not None else 0,
                most_similar=mem.names[other] if other is not None else None,
            ))
            if not fixed[q]:
                warnings.append(
                    f"stored pattern {name!r} is not a fixed point under order {mem.order}: "
                    f"recalling it costs energy (largest overlap {patterns[-1].max_overlap} of "
                    f"{mem.n} with {patterns[-1].most_similar!r})")
        return MemoriesInfo(names=mem.names, n=mem.n, order=mem.order, count=mem.count,
                            patterns=patterns, warnings=warnings, perception=self.perception,
                            energy=mem.energy, pipeline=self.pipeline())
