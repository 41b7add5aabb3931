"""The validated spec of a procedural residential block."""

from __future__ import annotations

from typing import Any

from pydantic import Field, ValidationError, model_validator

from uasnav.config import FrozenModel, format_validation_error
from uasnav.errors import ConfigError


class LayoutSpec(FrozenModel):
    """Size, resolution, seed and density knobs of a generated suburb.

    The default is the paper's 400 m x 300 m block plus a 60 m margin on every side at 0.1 m/px
    (5200 x 4200 px). Geometry lives in "layout metres": ``x_m`` east from the west edge,
    ``y_m`` south from the north edge, so a pixel ``(col, row)`` is centred at
    ``((col + 0.5) * gsd_m, (row + 0.5) * gsd_m)``.
    """

    width_m: float = Field(default=520.0, gt=0.0, le=4000.0, description="east-west extent")
    height_m: float = Field(default=420.0, gt=0.0, le=4000.0, description="north-south extent")
    gsd_m: float = Field(default=0.1, gt=0.0, le=1.0, description="ground sample distance, m/px")
    seed: int = Field(default=0, ge=0)
    street_spacing_m: float = Field(default=92.0, ge=50.0, le=300.0, description="between east-west streets")
    cross_street_spacing_m: float = Field(
        default=190.0, ge=80.0, le=600.0, description="between cross streets"
    )
    street_curvature: float = Field(
        default=1.0, ge=0.0, le=2.0, description="0 straight grid, 1 suburban curves"
    )
    lot_frontage_m: tuple[float, float] = (17.0, 25.0)
    lot_depth_m: tuple[float, float] = (30.0, 40.0)
    vacant_lot_fraction: float = Field(default=0.05, ge=0.0, le=0.5)
    pool_fraction: float = Field(default=0.2, ge=0.0, le=1.0)
    trees_per_lot: float = Field(default=2.6, ge=0.0, le=12.0)
    park_tree_density_per_ha: float = Field(default=90.0, ge=0.0, le=600.0)
    cars_per_lot: float = Field(default=1.1, ge=0.0, le=4.0)
    street_parking_fraction: float = Field(default=0.12, ge=0.0, le=1.0)

    def __init__(self, **data: Any) -> None:
        # A bad size or seed is a user mistake: report it as one ConfigError line.
        try:
            super().__init__(**data)
        except ValidationError as error:
            raise ConfigError(format_validation_error(error, "LayoutSpec")) from None

    @model_validator(mode="after")
    def _ranges(self) -> LayoutSpec:
        for name in ("lot_frontage_m", "lot_depth_m"):
            low, high = getattr(self, name)
            if not 8.0 <= low <= high <= 80.0:
                raise ValueError(
                    f"{name} must be (low, high) with 8 <= low <= high <= 80 m, got {(low, high)}"
                )
        return self

    @property
    def shape_px(self) -> tuple[int, int]:
        """(rows, cols) of the layout rasters."""
        return (round(self.height_m / self.gsd_m), round(self.width_m / self.gsd_m))


__all__ = ["LayoutSpec"]
