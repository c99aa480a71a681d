"""A fabrication order over HTTP: what to make it from, which product, and how."""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Product = Literal["motif", "run", "pieces", "mould", "profile"]


class FabricationSource(BaseModel):
    """Exactly one of ``scan_id`` (a relief scan, or for a profile any moulding scan) or
    ``segmentation_id`` (a finished segmentation job: its motif, axis and period)."""

    model_config = ConfigDict(extra="forbid")

    scan_id: str | None = None
    segmentation_id: str | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> FabricationSource:
        if (self.scan_id is None) == (self.segmentation_id is None):
            raise ValueError("give exactly one of scan_id or segmentation_id")
        return self


class PrinterParameters(BaseModel):
    """The printer the estimates are made for (FDM; defaults: a 0.4 mm nozzle printing PLA)."""

    model_config = ConfigDict(extra="forbid")

    speed_mm_s: float = Field(default=60.0, gt=0, le=1000)
    layer_height_mm: float = Field(default=0.2, gt=0, le=2)
    line_width_mm: float = Field(default=0.4, gt=0, le=3)
    infill: float = Field(default=0.2, ge=0, le=1)
    density_g_cm3: float = Field(default=1.24, gt=0, le=25)


class FabricationParameters(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scan_units: Literal["mm", "cm", "m", "in", "ft"] | None = Field(
        default=None, description="the scan's coordinates are in these (default: its units)"
    )
    thickness_mm: float = Field(
        default=5.0, gt=0, le=200, description="the flat back, behind the deepest point"
    )
    length_mm: float | None = Field(
        default=None, gt=0, le=50_000, description="run (and pieces): the length to fill"
    )
    phase_mm: float = Field(default=0.0, ge=0, le=50_000, description="where the run starts")
    corner_angle_deg: float | None = Field(
        default=None, ge=30, le=330, description="run: add a corner for walls at this angle"
    )
    corner_leg_mm: float | None = Field(default=None, gt=0, le=5_000)
    order_length_mm: float | None = Field(
        default=None, gt=0, le=1_000_000, description="moulding to replace (workflow comparison)"
    )
    build_volume_mm: tuple[float, float, float] = Field(
        default=(250.0, 210.0, 210.0), description="the printer's x, y, z"
    )
    pins: bool | None = Field(default=None, description="registration pins (default: pieces)")
    wall_mm: float = Field(default=10.0, gt=0, le=200, description="mould: silicone wall")
    mould_box: bool = Field(default=False, description="mould: also the box to pour it in")
    box_wall_mm: float = Field(default=3.0, gt=0, le=50)
    profile: list[tuple[float, float]] | None = Field(
        default=None,
        min_length=2,
        max_length=20_000,
        description="profile: the edge as (y, z) mm, out from the wall and up it, from the "
        "bottom; omitted, it is cut from the scan across its axis",
    )
    profile_at: float = Field(default=0.5, gt=0, lt=1, description="where to cut the scan")
    profile_thickness_mm: float = Field(default=3.0, gt=0, le=50)
    profile_margin_mm: float | None = Field(default=None, gt=0, le=1_000)
    printer: PrinterParameters = PrinterParameters()

    @field_validator("build_volume_mm")
    @classmethod
    def _build_volume(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(v) and 0 < v <= 5_000 for v in value):
            raise ValueError("each build volume side must be a positive number of mm (<= 5000)")
        return value

    @field_validator("profile")
    @classmethod
    def _finite(cls, value: list[tuple[float, float]] | None) -> list[tuple[float, float]] | None:
        if value is not None and not all(math.isfinite(c) for point in value for c in point):
            raise ValueError("profile points must be finite numbers")
        return value


class FabricationRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    source: FabricationSource
    product: Product
    parameters: FabricationParameters = FabricationParameters()

    def job_params(self) -> dict[str, Any]:
        return self.model_dump(mode="json")
