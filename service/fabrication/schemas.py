"""A fabrication order over HTTP: what to make it from, which product, and how."""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from workers.geometry.fabrication.estimates import PrinterSettings
from workers.geometry.fabrication.order_parts import Order
from workers.geometry.fabrication.products import PRODUCTS
from workers.geometry.units import DECLARABLE_UNITS

#: The algorithm's defaults are the API's: one copy, in ``Order`` and ``PrinterSettings``.
_ORDER = Order("motif")
_PRINTER = PrinterSettings()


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

    speed_mm_s: float = Field(default=_PRINTER.print_speed_mm_s, gt=0, le=1000)
    layer_height_mm: float = Field(default=_PRINTER.layer_height_mm, gt=0, le=2)
    line_width_mm: float = Field(default=_PRINTER.line_width_mm, gt=0, le=3)
    infill: float = Field(default=_PRINTER.infill, ge=0, le=1)
    density_g_cm3: float = Field(default=_PRINTER.density_g_cm3, gt=0, le=25)


class FabricationParameters(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scan_units: str | None = Field(
        default=None,
        description="the scan's coordinates are in these (default: its units)",
        json_schema_extra={"enum": list(DECLARABLE_UNITS)},
    )
    thickness_mm: float = Field(
        default=_ORDER.thickness_mm,
        gt=0,
        le=200,
        description="the flat back, behind the deepest point",
    )
    length_mm: float | None = Field(
        default=None, gt=0, le=50_000, description="run (and pieces): the length to fill"
    )
    phase_mm: float = Field(
        default=_ORDER.phase_mm, ge=0, le=50_000, description="where the run starts"
    )
    corner_angle_deg: float | None = Field(
        default=None, ge=30, le=330, description="run: add a corner for walls at this angle"
    )
    corner_leg_mm: float | None = Field(default=None, gt=0, le=5_000)
    order_length_mm: float | None = Field(
        default=None, gt=0, le=1_000_000, description="moulding to replace (workflow comparison)"
    )
    build_volume_mm: tuple[float, float, float] = Field(
        default=_ORDER.build_volume_mm, description="the printer's x, y, z"
    )
    pins: bool | None = Field(default=None, description="registration pins (default: pieces)")
    wall_mm: float = Field(default=_ORDER.wall_mm, gt=0, le=200, description="mould: silicone wall")
    mould_box: bool = Field(
        default=_ORDER.mould_box, description="mould: also the box to pour it in"
    )
    box_wall_mm: float = Field(default=_ORDER.box_wall_mm, gt=0, le=50)
    mould_parts: Literal[1, 2] = Field(
        default=1,
        description="mould: 2 for a two-part silicone mould split at a parting plane, with "
        "keys (undercut ornament)",
    )
    pin_clearance_mm: float = Field(
        default=_ORDER.pin_clearance_mm,
        ge=0,
        le=2,
        description="pieces: how much wider in radius a pin's hole is than the pin (the fit "
        "your printer needs)",
    )
    pin_chamfer_mm: float = Field(
        default=_ORDER.pin_chamfer_mm, ge=0, le=2, description="pieces: the pin tip's bevel"
    )
    profile: list[tuple[float, float]] | None = Field(
        default=None,
        min_length=2,
        max_length=20_000,
        description="profile: the edge as (y, z) mm, out from the wall and up it, from the "
        "bottom; omitted, it is cut from the scan across its axis",
    )
    profile_at: float = Field(
        default=_ORDER.profile_at, gt=0, lt=1, description="where to cut the scan"
    )
    profile_thickness_mm: float = Field(default=_ORDER.profile_thickness_mm, gt=0, le=50)
    profile_margin_mm: float | None = Field(default=None, gt=0, le=1_000)
    printer: PrinterParameters = PrinterParameters()

    @field_validator("scan_units")
    @classmethod
    def _units(cls, value: str | None) -> str | None:
        if value is not None and value not in DECLARABLE_UNITS:
            raise ValueError(f"scan_units must be one of {', '.join(DECLARABLE_UNITS)}")
        return value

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
    product: str = Field(
        json_schema_extra={"enum": list(PRODUCTS)},
        description="; ".join(f"`{name}`: {p.summary}" for name, p in PRODUCTS.items()),
    )
    parameters: FabricationParameters = FabricationParameters()

    @field_validator("product")
    @classmethod
    def _registered(cls, value: str) -> str:
        if value not in PRODUCTS:  # read per request: the registry, not a copy of it
            raise ValueError(f"product must be one of {', '.join(PRODUCTS)}, not {value!r}")
        return value

    def job_params(self) -> dict[str, Any]:
        return self.model_dump(mode="json")
