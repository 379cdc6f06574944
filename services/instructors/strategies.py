"""The online instructors' advice: pure functions of the scene, a random generator and params.

The study's three (DESIGN): ``reliable`` suggests a cell holding a clean stored pattern,
``less-reliable`` a noisy or occluded one, ``random`` any cell, each uniformly. Beyond
the study: ``mixed`` (reliable with probability ``reliability``, else less reliable),
``adversarial`` (among the most degraded cells, which cost the memory the most energy) and
``scheduled`` (mixed, its reliability changing over the session: swapped at a step, or
drifting; the only advice that reads the learner's step).
The human instructor is not here: it waits for a person (see ``console.py``).

Advice never depends on the robot's current state beyond its range check: in the study
the instructor only decides the next state.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from domain.errors import Conflict, Invalid
from services.screen.schemas import CellInfo, SceneLayout

#: how many of the most degraded cells the adversarial instructor chooses among
#: (more when several tie with the last); in the built-in scene the five heavy-noise
#: cells tie, the kind the study's robot paid the most for.
ADVERSARIAL_POOL = 3


class NoCandidate(Conflict):
    """The scene has no cell of the kind an instructor suggests (e.g. no stored pattern)."""


def degradation(cell: CellInfo) -> float:
    """The share of a variant's picture overwritten: its noise rate, or its occluded area
    (its boxes' areas summed).

    Both estimate how far the picture is from the stored pattern, so both rank on one
    scale; a kind with no known measure (one added later), or params missing, ranks as
    undegraded.
    """
    params = cell.params
    try:
        if cell.kind == "noisy":
            return float(params["noise"])
        if cell.kind == "occluded":
            boxes = params["boxes"] if "boxes" in params else [params["box"]]
            area = 0.0
            for box in boxes:
                x0, y0, x1, y1 = (float(v) for v in box)
                area += max(0.0, x1 - x0) * max(0.0, y1 - y0)
            # rounded so equal areas tie (1.0 - 0.55 is not 0.45 in floating point)
            return round(min(area, 1.0), 9)
    except (KeyError, TypeError, ValueError):  # a hand-made layout may omit or garble them
        pass
    return 0.0


@dataclass(frozen=True)
class SceneView:
    """What the instructors know of a scene, worked out once per layout."""

    n_cells: int
    stored: tuple[int, ...]
    variants: tuple[int, ...]
    worst: tuple[int, ...]  # the adversarial pool, most degraded first

    @classmethod
    def of(cls, layout: SceneLayout) -> SceneView:
        variants = [c for c in layout.cells if c.kind != "stored"]
        ranked = sorted(variants, key=lambda c: (-degradation(c), c.id))
        worst: list[int] = []
        if ranked:
            cut = degradation(ranked[min(ADVERSARIAL_POOL, len(ranked)) - 1])
            worst = [c.id for c in ranked if degradation(c) >= cut]
        return cls(
            n_cells=layout.n_cells,
            stored=tuple(c.id for c in layout.cells if c.kind == "stored"),
            variants=tuple(c.id for c in variants),
            worst=tuple(worst),
        )


def _pick(cells: tuple[int, ...], rng: np.random.Generator, lacking: str) -> int:
    if not cells:
        raise NoCandidate(f"the scene has {lacking}, so this instructor has nothing to suggest")
    return int(cells[rng.integers(len(cells))])


def reliable(view: SceneView, rng: np.random.Generator) -> int:
    return _pick(view.stored, rng, "no cell with a clean stored pattern")


def less_reliable(view: SceneView, rng: np.random.Generator) -> int:
    return _pick(view.variants, rng, "no noisy or occluded cell")


def random_cell(view: SceneView, rng: np.random.Generator) -> int:
    return int(rng.integers(view.n_cells))


def mixed(view: SceneView, rng: np.random.Generator, reliability: float) -> int:
    return reliable(view, rng) if rng.random() < reliability else less_reliable(view, rng)


def adversarial(view: SceneView, rng: np.random.Generator) -> int:
    return _pick(view.worst, rng, "no noisy or occluded cell")


def reliability_at(step: float, reliability: float, reliability_after: float, after: float, over: float) -> float:
    """``scheduled``'s P(reliable) at learner step ``step``: ``reliability`` before step ``after``,
    then moving linearly to ``reliability_after`` over ``over`` steps (0: at once, from step ``after``)."""
    if step < after:
        return reliability
    if over <= 0:
        return reliability_after
    return reliability + (reliability_after - reliability) * min(1.0, (step - after) / over)


def scheduled(view: SceneView, rng: np.random.Generator, reliability: float, reliability_after: float,
              after: float, over: float, step: int = 0) -> int:
    p = reliability_at(step, reliability, reliability_after, after, over)
    return reliable(view, rng) if rng.random() < p else less_reliable(view, rng)


@dataclass(frozen=True)
class Param:
    description: str
    default: float
    low: float
    high: float

    def parse(self, name: str, raw: str) -> float:
        try:
            value = float(raw)
        except ValueError:
            raise Invalid(f"{name} must be a number, got {raw!r}") from None
        if not self.low <= value <= self.high:  # also refuses nan
            raise Invalid(f"{name} must be within [{self.low:g}, {self.high:g}], got {raw!r}")
        return value


@dataclass(frozen=True)
class Strategy:
    name: str
    description: str
    choose: Callable[..., int]
    params: Mapping[str, Param] = field(default_factory=dict)
    #: its advice reads the learner's step (``choose(..., step=k)``); the others' never does
    uses_step: bool = False

    def advise(self, view: SceneView, rng: np.random.Generator, params: Mapping[str, float],
               step: int | None = None) -> int:
        """Its advice under bound ``params`` at learner step ``step`` (0 when not given)."""
        if self.uses_step:
            return self.choose(view, rng, **params, step=step or 0)
        return self.choose(view, rng, **params)

    def bind(self, raw: Mapping[str, str | None]) -> dict[str, float]:
        """This strategy's params from the request (defaults filled); refuses ones it does not take."""
        given = {k: v for k, v in raw.items() if v is not None}
        unknown = sorted(set(given) - set(self.params))
        if unknown:
            takes = ", ".join(self.params) or "none"
            raise Invalid(f"instructor {self.name!r} takes no parameter {unknown[0]!r} (it takes: {takes})")
        return {
            name: param.parse(name, given[name]) if name in given else param.default
            for name, param in self.params.items()
        }


STRATEGIES: dict[str, Strategy] = {
    s.name: s
    for s in (
        Strategy("reliable", "suggests a cell holding a clean copy of a stored pattern", reliable),
        Strategy("less-reliable", "suggests a noisy or occluded cell", less_reliable),
        Strategy("random", "suggests any cell, uniformly", random_cell),
        Strategy(
            "mixed",
            "reliable with probability `reliability`, otherwise less reliable",
            mixed,
            {"reliability": Param("probability of reliable advice", 0.5, 0.0, 1.0)},
        ),
        Strategy(
            "adversarial",
            f"suggests one of the {ADVERSARIAL_POOL} most degraded cells (highest noise rate or "
            "occluded area), which tend to cost the memory the most energy",
            adversarial,
        ),
        Strategy(
            "scheduled",
            "mixed on a schedule: reliable with probability `reliability` until step `after`, which then "
            "moves to `reliability_after` over `over` steps (0: at once; a swap), e.g. 1 -> 0 at step 250, "
            "or 1 -> 0 over 500 steps (a drift); the step is the learner's (?step=)",
            scheduled,
            {"reliability": Param("probability of reliable advice until step `after`", 0.5, 0.0, 1.0),
             "reliability_after": Param("probability of reliable advice once the change is over", 0.5, 0.0, 1.0),
             "after": Param("the learner step at which the change starts", 0.0, 0.0, 1e9),
             "over": Param("steps the change takes (0: at once)", 0.0, 0.0, 1e9)},
            uses_step=True,
        ),
    )
}

#: every strategy's parameter names (a request's query is read for these; each strategy refuses
#: the ones it does not take)
STRATEGY_PARAMS: tuple[str, ...] = tuple(dict.fromkeys(p for s in STRATEGIES.values() for p in s.params))
#: the largest learner step a suggestion takes
MAX_STEP = 10**9


def advice_rng(seed: int) -> np.random.Generator:
    """The generator of seeded advice: the seed alone decides it. A session's seed for a step's
    advice is already that step's own draw (a child of its run's seed tree), so nothing of the
    request needs mixing in; a seeded answer is a pure function of (seed, instructor, state,
    params) all the same."""
    return np.random.default_rng(seed)
