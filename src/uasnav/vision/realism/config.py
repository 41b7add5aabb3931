"""What the realism benchmark measures: matchers, conditions, epochs, frames, pose jitter (``RealismConfig``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from uasnav.config import FrozenModel
from uasnav.vision.realism.matchers import matcher_spec

#: Synthetic epochs measured by default (the issue's presets and the reference itself).
DEFAULT_EPOCHS: tuple[int, ...] = (0, 1, 2, 4, 6, 10)
#: The aim: synthetic within this fraction of the real ratio at the same gap.
TOLERANCE = 0.25


class RealismConfig(FrozenModel):
    """What the realism benchmark measures (frames, poses, matchers, epochs)."""

    matchers: tuple[str, ...] = ("sift", "xfeat")
    conditions: tuple[str, ...] = ("reference",)
    epochs: tuple[int, ...] = DEFAULT_EPOCHS
    frames: int = Field(default=24, ge=3, le=2000, description="frames per synthetic condition and epoch")
    real_frames: int = Field(default=18, ge=3, le=2000, description="frames per real pair of dates")
    tile_px: tuple[int, int] | None = Field(
        default=None, description="tile and frame size (W, H); default the world's matching tile (640 x 480)"
    )
    synthetic_gsd_m: float | None = Field(
        default=None,
        gt=0.0,
        le=50.0,
        description="ground sample distance of the synthetic tiles and frames (default: the world's "
        "matching tiles'); set it to a real pair's to compare the same footprints (real rows always "
        "use each imagery's own)",
    )
    offset_fraction: float = Field(default=0.03, ge=0.0, le=0.3, description="pose offset, of the footprint")
    heading_deg: float = Field(default=3.0, ge=0.0, le=45.0, description="heading jitter (uniform +-)")
    scale_jitter: float = Field(
        default=0.03, ge=0.0, le=0.3, description="footprint scale jitter (uniform +-)"
    )
    all_pairs: bool = Field(
        default=False, description="real: every ordered pair of dates, not only REF -> each"
    )
    tolerance: float = Field(default=TOLERANCE, gt=0.0, lt=1.0)
    seed: int = Field(default=0, ge=0)
    threads: int = Field(default=1, ge=1, le=64)
    scenes: tuple[Literal["flat", "3d"], ...] = Field(
        default=("flat",), description="synthetic frames: nadir views of the mosaic, and the 3D camera's"
    )
    recogniser: str = Field(
        default="default",
        description="recogniser preset whose per-frame recognition rate is reported ('default': the "
        "recogniser's default preset; 'none': no recognition column)",
    )

    @field_validator("epochs")
    @classmethod
    def _whole_years(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        from uasnav.perturbation import MAX_EPOCH_YEARS

        bad = [n for n in value if not 0 <= n <= MAX_EPOCH_YEARS]
        if bad or not value:
            raise ValueError(
                f"epoch_years must be a whole number from 0 to {MAX_EPOCH_YEARS}, got {bad or 'none'}"
            )
        return value

    @field_validator("recogniser")
    @classmethod
    def _known_preset(cls, value: str) -> str:
        from uasnav.vision.recognizer import PRESETS

        if value not in ("default", "none") and value not in PRESETS:
            raise ValueError(
                f"unknown recogniser preset {value!r}; choose 'default', 'none' or one of {', '.join(PRESETS)}"
            )
        return value

    @property
    def recogniser_preset(self) -> str | None:
        """The preset whose recognition rate is measured (None: none)."""
        if self.recogniser == "none":
            return None
        if self.recogniser == "default":
            from uasnav.vision.recognizer import DEFAULT_PRESET

            return DEFAULT_PRESET
        return self.recogniser

    @field_validator("scenes")
    @classmethod
    def _some_scene(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value:
            raise ValueError("give at least one scene")
        return value

    @field_validator("matchers")
    @classmethod
    def _known_matchers(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value:
            raise ValueError("give at least one matcher")
        for name in value:
            matcher_spec(name)  # raises with the valid names
        return value
