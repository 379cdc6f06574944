"""A sweep file (TOML or YAML) -> Ray Tune's search space, and the trials it holds.

    search = "grid"            # or "random" / "optuna" (then: trials = N, sampler_seed = S)
    reference = "reliable"     # whose trust margin the table and plot show (and optuna maximizes)

    [fixed]                    # the same in every trial
    runs = 2
    iterations = 60

    [sweep]                    # grid: a list of values each; random, optuna: a list (a choice)
    epsilon = [0.1, 0.3, 0.5]  # or {uniform = [a, b]}, {loguniform = [a, b]}, {randint = [a, b]}
    gamma = [0.2, 0.4, 0.8]
    camera.noise_sigma = [2, 8, 16]   # a field of the simulated camera (CameraModel)

[sweep] becomes Tune's search space (``tune.grid_search``, ``tune.choice``, ``tune.uniform``,
``tune.loguniform``, ``tune.randint``) beside the [fixed] values; Tune draws the points. A
point's trial holds the experiment's and the learner's names with their values (defaults
filled in), plus the instructors' parameters and ``camera.<field>`` settings given (only
those: a trial without them keeps the id it had before they existed), so its id, a hash of
them, changes whenever anything that shapes its experiment does.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomllib
from pydantic import ValidationError

from clients.pepper.profiles import camera_model
from domain.errors import Invalid
from domain.params import explain
from domain.sarsa import LearnerParams
from services.agent.schemas import ExperimentCreate, Learner
from services.instructors.strategies import STRATEGIES
from services.memory.settings import PERCEPTIONS


class SweepConfigError(Invalid, ValueError):
    """A sweep file that cannot be run; the message names the key and what is wrong."""


EXPERIMENT_KEYS = ("runs", "iterations", "seed", "instructors")
LEARNER_KEYS = tuple(Learner.model_fields)
#: the instructors' parameters (``reliability`` of mixed), sent only to the instructors that take them
INSTRUCTOR_KEYS = tuple(dict.fromkeys(p for s in STRATEGIES.values() for p in s.params))
#: ``camera.<field>``: a field of the simulated robot's CameraModel, sent as ExperimentCreate.camera
CAMERA = "camera."
#: the memory's perception profile of the trial's system (counted in the trial's id only when set)
PERCEPTION = "perception"
KNOWN = (*EXPERIMENT_KEYS, *LEARNER_KEYS, *INSTRUCTOR_KEYS, "scene", PERCEPTION, CAMERA + "<field>")
SEARCHES = ("grid", "random", "optuna")
DISTRIBUTIONS = ("uniform", "loguniform", "randint")


@dataclass(frozen=True)
class Trial:
    """One experiment of the sweep: its parameters (JSON values) and their hash."""

    params: dict[str, Any]

    @property
    def id(self) -> str:
        return trial_id(self.params)

    def request(self) -> ExperimentCreate:
        p = self.params
        return ExperimentCreate(
            instructors=list(p["instructors"]), runs=p["runs"], iterations=p["iterations"], seed=p["seed"],
            robot="sim", learner=Learner(**{k: p[k] for k in LEARNER_KEYS}),
            params_by_instructor=self.params_by_instructor, camera=self.camera,
        )

    @property
    def params_by_instructor(self) -> dict[str, dict[str, Any]]:
        """Each instructor's parameters among the trial's (``reliability`` to mixed only)."""
        p = self.params
        return {name: taken for name in dict.fromkeys(p["instructors"])
                if (taken := {k: p[k] for k in STRATEGIES[name].params if k in p})}

    @property
    def camera(self) -> dict[str, Any]:
        """The simulated camera's settings: the ``camera.<field>`` parameters, prefix off."""
        return {k.removeprefix(CAMERA): v for k, v in self.params.items() if k.startswith(CAMERA)}

    @property
    def scene(self) -> Path | None:
        return Path(self.params["scene"]) if self.params.get("scene") else None

    @property
    def perception(self) -> str | None:
        """The memory's perception profile; None: the memory's own setting."""
        return self.params.get(PERCEPTION)


@dataclass(frozen=True)
class Sweep:
    name: str
    search: str
    reference: str
    swept: tuple[str, ...]  #: the names varied, in the file's order
    space: dict[str, Any]  #: Ray Tune's param_space: the [fixed] values and [sweep]'s search space
    samples: int  #: Tune's num_samples: 1 for a grid (every point), else the points drawn
    count: int  #: the trials Tune runs (a random draw that repeats a point runs again)
    sampler_seed: int
    #: grid and random: the distinct trials Tune draws, in the table's order (a grid's in the
    #: file's order); optuna: none, its points depend on the results
    trials: tuple[Trial, ...]
    key: str  #: what the sweep's Tune experiment is named after: another file, another experiment
    source: dict[str, Any] = field(default_factory=dict)  #: the file as read


def trial_id(params: Mapping[str, Any]) -> str:
    """A stable hash of a trial's parameters (key order and float spelling do not matter)."""
    canonical = json.dumps(params, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def resolve(point: Mapping[str, Any]) -> Trial:
    """The trial at a point of the sweep's space: defaults filled in, checked as the agent
    checks an experiment (SweepConfigError naming the key otherwise)."""
    return _validated(_resolve(point))


def read_file(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepConfigError(f"cannot read the sweep file {path}: {exc}") from exc
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SweepConfigError(f"{path} is not valid TOML: {exc}") from exc
    elif suffix in (".yaml", ".yml"):
        import yaml  # PyYAML comes with uvicorn[standard]

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise SweepConfigError(f"{path} is not valid YAML: {exc}") from exc
    else:
        raise SweepConfigError(f"{path}: a sweep file ends in .toml, .yaml or .yml")
    if not isinstance(data, dict):
        raise SweepConfigError(f"{path}: the top level must be a table of settings")
    return data


def load_sweep(path: str | Path, *, perception: str | None = None) -> Sweep:
    """Read and check a sweep file; every trial's experiment request is validated here.
    ``perception`` (``--perception``): the profile of every trial, as ``perception`` in [fixed]."""
    path = Path(path)
    return build_sweep(read_file(path), name=path.stem, base=path.parent, perception=perception)


def build_sweep(data: Mapping[str, Any], *, name: str = "sweep", base: Path = Path("."),
                perception: str | None = None) -> Sweep:
    unknown = sorted(set(data) - {"search", "reference", "trials", "sampler_seed", "fixed", "sweep", "name"})
    if unknown:
        raise SweepConfigError(f"unknown top-level key {unknown[0]!r}; the keys are search, reference, trials, "
                               "sampler_seed, name, [fixed] and [sweep]")
    search = data.get("search", "grid")
    if search not in SEARCHES:
        raise SweepConfigError(f"search must be 'grid', 'random' or 'optuna', got {search!r}")
    fixed = _table(data, "fixed")
    sweep = _table(data, "sweep")
    for key in (*fixed, *sweep):
        _check_key(key)
    both = sorted(set(fixed) & set(sweep))
    if both:
        raise SweepConfigError(f"{both[0]!r} is both in [fixed] and in [sweep]; keep one")
    if perception is not None:
        if PERCEPTION in fixed or PERCEPTION in sweep:
            raise SweepConfigError(f"--perception {perception}: the sweep file sets perception too; keep one")
        fixed[PERCEPTION] = perception
    if "scene" in fixed:
        fixed["scene"] = _scene(fixed["scene"], base)
    if isinstance(sweep.get("scene"), list):
        sweep["scene"] = [_scene(v, base) for v in sweep["scene"]]
    samples, seed = 1, data.get("sampler_seed", 0)
    if search == "grid":
        if "trials" in data or "sampler_seed" in data:
            raise SweepConfigError("trials and sampler_seed are for search = 'random' or 'optuna'; a grid runs "
                                   "every combination")
    else:
        samples = data.get("trials")
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
            raise SweepConfigError(f"search = {search!r} needs trials = N (a positive integer), got {samples!r}")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise SweepConfigError(f"sampler_seed must be a non-negative integer, got {seed!r}")
    space = {**fixed, **_space(search, sweep)}
    reference = data.get("reference", "reliable")
    trials: dict[str, Trial] = {}
    count = samples
    if search == "optuna":
        checked = [resolve(point) for point in _probes(space)]
    else:
        points = _points(space, samples, seed)
        count = len(points)
        if search == "grid":  # Tune's grid order -> the file's: the first name varies slowest
            points.sort(key=lambda p: [_distinct(sweep[k]).index(p[k]) for k in sweep])
        for point in points:
            trial = resolve(point)
            trials.setdefault(trial.id, trial)
        checked = list(trials.values())
    if not any(reference in t.params["instructors"] for t in checked):
        raise SweepConfigError(f"reference instructor {reference!r} is in no trial's instructors: set reference "
                               "to one of them (the margin is its mean final reward minus the best other's)")
    key = trial_id({"search": search, "fixed": fixed, "sweep": sweep, "trials": samples, "sampler_seed": seed,
                    **({"reference": reference} if search == "optuna" else {})})  # optuna maximizes its margin
    return Sweep(name=str(data.get("name", name)), search=search, reference=reference, swept=tuple(sweep),
                 space=space, samples=samples, count=count, sampler_seed=seed, trials=tuple(trials.values()), key=key,
                 source=dict(data))


def _table(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    """[fixed] or [sweep], a nested camera table (TOML's ``camera.noise_sigma = ...`` is one)
    flattened into ``camera.<field>`` names."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise SweepConfigError(f"[{key}] must be a table of name = value, got {type(value).__name__}")
    table: dict[str, Any] = {}
    for name, item in value.items():
        pairs = {name: item}
        if name == "camera":
            if not isinstance(item, dict):
                raise SweepConfigError(f"[{key}] camera must be a table of the camera's fields "
                                       f"(camera.noise_sigma = ...), got {item!r}")
            pairs = {CAMERA + k: v for k, v in item.items()}
        for flat, v in pairs.items():
            if flat in table:
                raise SweepConfigError(f"[{key}] {flat!r} is given twice")
            table[flat] = v
    return table


def _check_key(key: str) -> None:
    """A known name; a camera field's name is checked with its value (by the agent's camera_model)."""
    if key.startswith(CAMERA) and key != CAMERA:
        return
    if key not in KNOWN:
        raise SweepConfigError(f"unknown parameter {key!r}; a sweep varies: {', '.join(KNOWN)}")


def _tune():
    try:
        from ray import tune
    except ImportError as exc:
        raise SweepConfigError("sweeps run on Ray Tune: pip install 'trustlab[sweep]'") from exc
    return tune


def _space(search: str, sweep: Mapping[str, Any]) -> dict[str, Any]:
    """[sweep] as Tune's search space: a grid of each list, or a distribution for each name."""
    tune = _tune()
    if search == "grid":
        for key, values in sweep.items():
            if not isinstance(values, list) or not values:
                raise SweepConfigError(f"[sweep] {key}: a grid needs a non-empty list of values, got {values!r}")
        return {key: tune.grid_search(_distinct(values)) for key, values in sweep.items()}
    return {key: _domain(tune, search, key, spec) for key, spec in sweep.items()}


def _distinct(values: list[Any]) -> list[Any]:
    """The values without repeats (1 and 1.0 are one), so a grid runs each point once."""
    return [v for i, v in enumerate(values) if v not in values[:i]]


def _domain(tune, search: str, key: str, spec: Any):
    if isinstance(spec, list) and spec:
        if search == "optuna" and not all(isinstance(v, (str, int, float)) for v in spec):
            raise SweepConfigError(f"[sweep] {key}: optuna chooses among numbers or strings, got {spec!r} "
                                   "(write instructors as 'a,b,c')")
        return tune.choice(spec)
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
        raise SweepConfigError(f"[sweep] {key}: give a list of choices or one of "
                               f"{{uniform | loguniform | randint = [low, high]}}, got {spec!r}")
    (kind, bounds), = spec.items()
    if not (isinstance(bounds, list) and len(bounds) == 2
            and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds)
            and bounds[0] < bounds[1]):
        raise SweepConfigError(f"[sweep] {key}: {kind} needs [low, high] with low < high, got {bounds!r}")
    low, high = bounds
    if kind == "randint":
        if not all(isinstance(b, int) for b in bounds):
            raise SweepConfigError(f"[sweep] {key}: randint bounds must be integers, got {bounds!r}")
        return tune.randint(low, high)  # high excluded
    if kind == "loguniform" and low <= 0:
        raise SweepConfigError(f"[sweep] {key}: loguniform needs low > 0, got {low!r}")
    return tune.loguniform(low, high) if kind == "loguniform" else tune.uniform(low, high)


def _points(space: Mapping[str, Any], samples: int, seed: int) -> list[dict[str, Any]]:
    """The points Tune's BasicVariantGenerator draws from ``space`` with this seed, in its order."""
    from ray.tune.search.variant_generator import generate_variants

    rng = np.random.default_rng(seed)
    return [point for _ in range(samples) for _, point in generate_variants(dict(space), random_state=rng)]


def _probes(space: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Points that reach each end of each range and each choice (the others at their first
    value): what can be checked of an adaptive search before it runs."""
    from ray.tune.search.sample import Categorical, Domain, Integer

    def ends(value):
        if not isinstance(value, Domain):
            return [value]
        if isinstance(value, Categorical):
            return list(value.categories)
        return [value.lower, value.upper - 1] if isinstance(value, Integer) else [value.lower, value.upper]

    first = {key: ends(value)[0] for key, value in space.items()}
    return [{**first, key: end} for key, value in space.items() for end in ends(value)]


def _scene(value: Any, base: Path) -> str | None:
    """A scene folder as an absolute path (relative ones from the sweep file's folder)."""
    if value is None:
        return None
    scene = Path(value) if Path(value).is_absolute() else base / value
    if not scene.is_dir():
        raise SweepConfigError(f"scene {value!r}: no such folder ({scene.resolve()})")
    return str(scene.resolve())


def _resolve(values: Mapping[str, Any]) -> dict[str, Any]:
    """Every parameter of the trial, defaults filled in from the agent's experiment request."""
    defaults = ExperimentCreate()
    params: dict[str, Any] = {
        "runs": defaults.runs, "iterations": defaults.iterations, "seed": defaults.seed,
        "instructors": list(defaults.instructors), **defaults.learner.model_dump(), "scene": None,
    }
    for key, value in values.items():
        params[key] = _instructors(value) if key == "instructors" else value
    return params


def _instructors(value: Any) -> list[str]:
    names = value.split(",") if isinstance(value, str) else value
    if not isinstance(names, list) or not all(isinstance(n, str) and n.strip() for n in names) or not names:
        raise SweepConfigError(f"instructors must be a list of names (or 'a,b,c'), got {value!r}")
    return [n.strip() for n in names]


def _validated(p: dict[str, Any]) -> Trial:
    """The trial, its values in the types the agent takes (so 1 and 1.0 give one trial id)."""
    if PERCEPTION in p and p[PERCEPTION] not in PERCEPTIONS:
        raise SweepConfigError(f"perception = {p[PERCEPTION]!r}: the profiles are {', '.join(PERCEPTIONS)}")
    for name in p["instructors"]:
        if name not in STRATEGIES:
            raise SweepConfigError(f"instructor {name!r} cannot be swept: the instructors that answer by "
                                   f"themselves are {', '.join(STRATEGIES)}")
    tuned = _instructor_params(p)
    try:
        request = Trial({**p, **tuned}).request()
        LearnerParams(**request.learner.model_dump())
    except (ValidationError, ValueError, TypeError) as exc:
        why = explain(exc, ExperimentCreate) if isinstance(exc, ValidationError) else str(exc)
        shown = {k: v for k, v in p.items() if k != "scene"}
        raise SweepConfigError(f"trial {shown} is not a valid experiment: {why}") from exc
    return Trial({**p, **request.model_dump(include={"runs", "iterations", "seed", "instructors"}),
                  **request.learner.model_dump(), **tuned, **_camera(request.camera)})


def _instructor_params(p: Mapping[str, Any]) -> dict[str, float]:
    """The trial's instructor parameters as floats, each checked by the instructors that take it."""
    tuned: dict[str, float] = {}
    for key in (k for k in INSTRUCTOR_KEYS if k in p):
        value = p[key]
        takers = [name for name in dict.fromkeys(p["instructors"]) if key in STRATEGIES[name].params]
        if not takers:
            owners = [name for name, s in STRATEGIES.items() if key in s.params]
            raise SweepConfigError(f"{key} is a parameter of {' and '.join(owners)}; no instructor of the trial "
                                   f"({', '.join(p['instructors'])}) takes it: add {owners[0]!r} to instructors")
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise SweepConfigError(f"{key} must be a number, got {value!r}")
        for name in takers:
            try:  # as the instructors service reads its query string
                STRATEGIES[name].bind({key: repr(float(value))})
            except Invalid as exc:
                raise SweepConfigError(f"{key} = {value!r} (for {name!r}): {exc.message}") from exc
        tuned[key] = float(value)
    return tuned


def _camera(fields: dict[str, Any]) -> dict[str, Any]:
    """The request's camera checked as the agent checks it, back as ``camera.<field>`` parameters
    in the model's types (so 8 and 8.0 give one trial id; a (low, high) range as a list)."""
    if not fields:
        return {}
    given = ", ".join(f"{CAMERA}{k} = {v!r}" for k, v in fields.items())
    try:  # the agent's own check: the types as JSON reads them, the bounds, unknown fields
        model = camera_model(fields)
    except (TypeError, ValueError) as exc:
        raise SweepConfigError(f"{given}: {exc}") from exc
    return {CAMERA + k: list(v) if isinstance(v := getattr(model, k), tuple) else v for k in fields}
