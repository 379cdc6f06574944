"""Request and answer models of the memory-energy service, shared with its client."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from domain.perception import Crop, EnergyRule, PerceptionName, Resize, Threshold

#: the OpenAPI document's word for "exactly one of pattern or image_png_b64" (the validators' rule)
ONE_INPUT = ConfigDict(json_schema_extra={"oneOf": [
    {"required": ["pattern"], "properties": {"pattern": {"type": "array"}}},
    {"required": ["image_png_b64"], "properties": {"image_png_b64": {"type": "string"}}},
]})
#: a bipolar vector, as the document declares it (the memory checks the values itself)
BIPOLAR = {"items": {"enum": [-1, 1]}, "minItems": 1}


class RecallRequest(BaseModel):
    """A perceived pattern: a bipolar vector, or an image to preprocess first."""

    model_config = ONE_INPUT

    pattern: list[int] | None = Field(None, description="N values of +1/-1 (N = 1024 for 32x32): as many as "
                                      "the stored patterns have (409 otherwise)", json_schema_extra=BIPOLAR)
    image_png_b64: str | None = Field(None, min_length=1, description="a PNG or JPEG image, base64")
    seed: int = Field(0, description="seeds the order units are visited in")
    max_sweeps: int | None = Field(None, ge=1, le=100_000)

    @model_validator(mode="after")
    def _one_input(self):
        if (self.pattern is None) == (self.image_png_b64 is None):
            raise ValueError("give exactly one of 'pattern' or 'image_png_b64'")
        return self


class RecallResponse(BaseModel):
    energy: int = Field(description="the cost of recall, by the memory's energy rule: units flipped until the "
                        "network settled (`flips`), or iterations at which the updated unit differs "
                        "from the input (`study`)")
    sweeps: int
    converged: bool
    recalled: str | None = Field(description="the stored pattern reached (or whose inverse), else null")
    relation: Literal["stored", "inverse", "mixture"]
    overlap: float = Field(description="signed normalised overlap with the nearest stored pattern")
    nearest: str = Field(description="the stored pattern with the largest |overlap|")
    changed_bits: int = Field(description="Hamming distance between the input and the fixed point")
    n: int


class StoredPattern(BaseModel):
    name: str
    fixed_point: bool = Field(description="whether it is a fixed point under the configured order")
    max_overlap: int = Field(description="largest |overlap| with another stored pattern")
    most_similar: str | None


class PerceptionInfo(BaseModel):
    """The perception a memory runs: its profile, and each part as it runs (the profile's, or
    the one set on its own over it)."""

    profile: PerceptionName = Field(description="the perception profile")
    crop: Crop = Field(description="`screen`: the screen found in the image; `fixed`: a fixed crop of it")
    resize: Resize = Field(description="the reduction to the patterns' size")
    threshold: Threshold = Field(description="the binarisation threshold, or `otsu`")
    order: int = Field(description="the Hopfield network's order (2 or 3)")
    energy: EnergyRule = Field(description="the energy rule")
    window: int | None = Field(description="U of the `study` energy rule (null under `flips`)")


class MemoriesInfo(BaseModel):
    names: list[str]
    n: int
    order: int
    count: int
    patterns: list[StoredPattern]
    warnings: list[str]
    perception: PerceptionName = Field("clean", description="the perception profile the service runs")
    energy: EnergyRule = Field("flips", description="the energy rule recalls use")
    pipeline: PerceptionInfo | None = Field(None, description="the perception that runs, part by part")


class NamedPattern(BaseModel):
    model_config = ONE_INPUT

    name: str = Field(min_length=1, max_length=200)
    pattern: list[int] | None = Field(None, json_schema_extra=BIPOLAR)
    image_png_b64: str | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _one_input(self):
        if (self.pattern is None) == (self.image_png_b64 is None):
            raise ValueError(f"pattern {self.name!r}: give exactly one of 'pattern' or 'image_png_b64'")
        return self


class MemoriesUpdate(BaseModel):
    patterns: list[NamedPattern] = Field(min_length=1, max_length=1000)
    order: Literal[2, 3] | None = None
