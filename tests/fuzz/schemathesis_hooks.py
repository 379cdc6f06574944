"""What the fuzzing adds to schemathesis: loaded by the CLI from ``SCHEMATHESIS_HOOKS``.

- :func:`refusals_say_what_is_wrong`, a check on top of schemathesis' own (``-c all``
  runs it too): a refusal is JSON with a readable ``detail``, as DESIGN asks.
- :func:`before_call`: the agent's sessions the fuzzer starts stay short (a few steps,
  one run per instructor), whatever size the schema allows.
- :func:`filter_failure`: the one kind of finding accepted, listed in :data:`BEYOND_THE_DOCUMENT`
  (schemathesis counts them, "dropped by filter_failure", in its report).
"""

from __future__ import annotations

import re

import schemathesis

#: body field -> (cap, the schema's maximum): a valid value above the cap is lowered to it,
#: so the request stays as valid (or as invalid) as it was generated
BOUNDS = {"iterations": (3, 1_000_000), "runs": (1, 1000)}


@schemathesis.check
def refusals_say_what_is_wrong(ctx, response, case) -> None:
    """A 4xx is JSON ``{"detail": "<a readable line>", ...}`` (DESIGN: never a bare refusal)."""
    if 400 <= response.status_code < 500:
        body = response.json()
        assert isinstance(body, dict) and isinstance(body.get("detail"), str) and body["detail"].strip(), (
            f"{response.status_code} without a readable detail: {response.text[:200]}")


@schemathesis.hook
def before_call(context, case, kwargs) -> None:
    if isinstance(case.body, dict):
        for key, (cap, maximum) in BOUNDS.items():
            value = case.body.get(key)
            if type(value) in (int, float) and cap < value <= maximum:  # 5.0 is an integer in JSON
                case.body[key] = cap


#: Schema-valid requests refused (422, or 415 for an image that is none: check
#: ``positive_data_acceptance``, ST202) for a rule no OpenAPI document can state:
#: reason -> (the operations, the refusals' ``detail``).
#: Everything a schema can say (types, ranges, patterns, "exactly one of", the camera's fields)
#: the documents say; what is left needs the content's meaning or another service's state.
BEYOND_THE_DOCUMENT: dict[str, tuple[frozenset[str], re.Pattern]] = {
    "an image is bytes of a PNG, JPEG or PNM picture: a string or byte schema cannot say so": (
        frozenset({"POST /recall", "POST /recall/image", "PUT /memories"}),
        re.compile(r"not valid base64|not a PNG, JPEG or PNM image|is truncated|could not be decoded"
                   r"|declares an empty image|empty body: send the image bytes|region .* lies outside")),
    "patterns stored together have one length, and distinct names: JSON Schema compares no two items": (
        frozenset({"PUT /memories"}),
        re.compile(r"all stored patterns must have the same length|stored pattern names must be unique")),
    "the study's energy rule needs two units or more, and the rule runs is the service's setting": (
        frozenset({"PUT /memories"}),
        re.compile(r"the study rule draws from units 0\.\.N-2: it needs N >= 2")),
    "a pattern recalled has the stored patterns' length, which PUT /memories sets: not fixed in a document": (
        frozenset({"POST /recall", "POST /recall/image"}),
        re.compile(r"pattern has \d+ values; the memory holds patterns of \d+")),
    "a voice command is English ('Open thirteen'): its grammar is the parser's, not a pattern's": (
        frozenset({"POST /command", "POST /monitors/{monitor}/command"}),
        re.compile(r"empty command|is not an open command|names no cell|does not name one cell number"
                   r"|there is no cell")),
    "cells are those of the scene the screen shows (and the instructors ask it for): not fixed in a document": (
        frozenset({"POST /open/{cell}", "POST /monitors/{monitor}/open/{cell}", "POST /console/answer",
                   "GET /instructors/{name}/suggest"}),
        re.compile(r"there is no cell -?\d+; the grid has cells|-?\d+ is out of range: the scene has cells")),
    "an instructor's parameters, and a seed's or a step's range as a decimal string, depend on the instructor "
    "named": (
        frozenset({"GET /instructors/{name}/suggest"}),
        re.compile(r"takes no parameters?|\b(reliability|reliability_after|after|over) must be"
                   r"|(seed|step) -?\d+ is out of range")),
    "the instructors are those the instructor service offers, asked when the work is posted": (
        frozenset({"POST /sessions", "POST /experiments"}),
        re.compile(r"^unknown instructor .*; the instructor service offers")),
    "a choosing session's instructors and trust_model go together, its labels are distinct (JSON Schema compares "
    "no two items), and a trust model's parameters are the model's (which the name picks)": (
        frozenset({"POST /sessions", "POST /experiments"}),
        re.compile(r"needs the trust_model that chooses|trust_model chooses among instructors|labels must be distinct"
                   r"|^trust model '[^']+' takes no parameter|^\w+ must be .*, got ")),
    "a rule across fields: the learner's q_low < q_high, a shard's index < count <= its runs": (
        frozenset({"POST /sessions", "POST /experiments"}),
        re.compile(r"q_low must be below q_high|shard \[-?\d+, -?\d+\]: give \[index, count\]|holds no run")),
    "a caregiver's cells and trust component are the scene's, its steps come in order, and only a caregiver "
    "takes (and needs) a session: the scene, the order and the instructor named are not fixed in a document": (
        frozenset({"POST /instructors/{name}/sessions", "POST /instructors/{name}/sessions/{session}/steps",
                   "GET /instructors/{name}/suggest"}),
        re.compile(r"-?\d+ is out of range: the scene has cells|the trust component has shape|the trust component"
                   r" holds NaN|starts from the trust component|must be cells 0 to|session is required")),
    "the camera's own check across the two ends of a range (low <= high): CameraModel's, not a schema's": (
        frozenset({"POST /sessions", "POST /experiments"}),
        re.compile(r"^(blur_sigma|gain|offset|run_gain|run_offset) range is reversed: ")),
}


@schemathesis.hook
def filter_failure(context, failure, case, response) -> bool:
    """Keep every finding but a refusal of :data:`BEYOND_THE_DOCUMENT`, on its operations only."""
    if failure.code != "ST202" or response.status_code not in (415, 422):
        return True
    try:
        detail = response.json().get("detail", "")
    except ValueError:
        return True
    operation = f"{case.operation.method.upper()} {case.operation.path}"
    return not any(operation in operations and pattern.search(detail)
                   for operations, pattern in BEYOND_THE_DOCUMENT.values())
