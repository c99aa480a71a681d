"""Requests for the two restoration jobs on a scan: cut one motif, peel the paint."""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, field_validator, model_validator


class SegmentationParams(BaseModel):
    """Tuning of the motif segmentation (seed 000 §4.1); each defaults to the paper's value
    or to the one measured in docs/segmentation.md."""

    model_config = ConfigDict(extra="forbid")

    simplify_faces: int | None = Field(
        default=None, ge=2_000, le=500_000, description="the analysis runs on this many faces"
    )  # the final cut is always made on the full-resolution scan
    edge_angle_degrees: float | None = Field(default=None, gt=0, lt=180)
    candidate_fraction: float | None = Field(default=None, gt=0, le=0.5)
    ransac_iterations: int | None = Field(default=None, ge=1, le=10_000)
    cut_where_plain: bool | None = Field(
        default=None,
        description="with an automatic anchor, cut where the ornament is plainest, between "
        "motifs (the default); false: through the anchor, as the paper does",
    )


class SegmentationRequest(BaseModel):
    """``anchor``: a vertex index of the scan, or a point [x, y, z] in its coordinates (the
    paper's manual path for complex motifs); omitted, the anchor is found automatically."""

    model_config = ConfigDict(extra="forbid")

    anchor: StrictInt | list[float] | None = None
    params: SegmentationParams = SegmentationParams()

    @field_validator("anchor")
    @classmethod
    def _anchor_shape(cls, value: int | list[float] | None) -> int | list[float] | None:
        if isinstance(value, int) and value < 0:
            raise ValueError("an anchor vertex index cannot be negative")
        if isinstance(value, list) and (
            len(value) != 3 or not all(math.isfinite(v) for v in value)
        ):
            raise ValueError("an anchor point is three finite coordinates [x, y, z]")
        return value

    def job_params(self) -> dict[str, Any]:
        return {
            "anchor": self.anchor,
            "params": self.params.model_dump(exclude_none=True),
        }


class EnhancementRequest(BaseModel):
    """Either ``preset`` or ``coefficients`` (the scale coefficients s_1, s_2, ... of seed
    000 Eq. 7, finest scale first; 1 everywhere returns the input)."""

    model_config = ConfigDict(extra="forbid")

    preset: Literal["smooth", "strong"] | None = None
    coefficients: list[float] | None = Field(default=None, min_length=1, max_length=64)
    peel_mm: float | None = Field(
        default=None, ge=0, le=10, description="move every vertex in this far (the paint film)"
    )

    @model_validator(mode="after")
    def _one_of(self) -> EnhancementRequest:
        if self.preset is not None and self.coefficients is not None:
            raise ValueError("give either a preset ('smooth' or 'strong') or coefficients")
        if self.preset is None and self.coefficients is None:
            raise ValueError("give either a preset ('smooth' or 'strong') or coefficients")
        if self.coefficients is not None and not all(
            math.isfinite(c) and -10 <= c <= 10 for c in self.coefficients
        ):
            raise ValueError("each coefficient must be a finite number between -10 and 10")
        return self

    def job_params(self) -> dict[str, Any]:
        return self.model_dump(exclude_none=True)
