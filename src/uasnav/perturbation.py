"""The one Perturbation spec: what differs between the satellite epoch and a flight.

A :class:`Perturbation` has two halves that are applied in different places:

* :class:`GroundCondition` (world space) changes what the ground looks like: season, sun (and so
  shadows), cloud shadows, wet roads, change over time (cars moved, houses built or
  demolished, trees grown), ``epoch_years``: a flight that many years after the reference
  imagery, with years of content change (renovations, trees, construction, cars), and
  ``imagery``: what images it (the map's orthophoto programme, with its own lean and
  resolution and, years on, another acquisition: camera response, sun, lean,
  misregistration; or a drone flight at its own date and time), see
  ``uasnav.world.procedural.epochs`` and ``.ground``. Every acquisition is a day of its own
  (every parked car moved, the garden clutter elsewhere) and a season's living surfaces (dry
  or green lawns, thinning crowns, fallen leaves). The world builder renders a mosaic for it;
  the simulator textures the ground with that mosaic.
* :class:`ImageEffects` (image space) is applied to each rendered frame: exposure, gamma, white
  balance, haze, falling rain/snow, sensor noise, blur, vignetting, JPEG compression, rolling
  shutter. Every flight preset carries :data:`DRONE_CAMERA`, the flight camera's own.

The same spec drives the simulator, the vision benchmark and missions. Named presets live in
:data:`CONDITIONS`; :func:`condition` looks one up with an error that lists the valid names.
Angles in user-facing specs are in degrees and say so in their names; code reads the ``_rad``
properties.

**Epoch names.** ``<condition>+<N>y`` (e.g. ``summer-noon-clear+4y``, ``reference+10y``) is that
condition ``N`` years later, for any whole ``N`` from 0 to :data:`MAX_EPOCH_YEARS`; the presets of
:data:`EPOCH_PRESETS_YEARS` are listed by :func:`epoch_condition_names`. ``+0y`` has exactly the
ground of the plain name. :data:`CONDITIONS` resolves such names on lookup (``name in CONDITIONS``,
``CONDITIONS[name]``) without listing them when iterated.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from typing import Any, Literal

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from uasnav.config import FrozenModel
from uasnav.errors import ConfigError

Season = Literal["spring", "summer", "autumn", "winter-bare", "winter-snow"]
#: What images the ground: an orthophoto programme (the map, and other years' orthophotos of it)
#: or the flight's own drone camera (``GroundCondition.imagery``).
Imagery = Literal["orthophoto", "drone"]
#: The longest year gap an epoch may have (``epoch_years``), and the named presets.
MAX_EPOCH_YEARS = 15
EPOCH_PRESETS_YEARS: tuple[int, ...] = (1, 2, 4, 6, 10)
SEASONS: tuple[str, ...] = ("spring", "summer", "autumn", "winter-bare", "winter-snow")


class SunSpec(FrozenModel):
    """Where the sun is: directly (elevation/azimuth) or from a date and local solar time.

    With ``date`` + ``solar_time_h`` the position follows from the world's latitude (see
    ``uasnav.world.sun``); ``solar_time_h = 12`` puts the sun on the meridian.
    Azimuth is measured from north, clockwise (a compass bearing of the sun).
    """

    elevation_deg: float | None = Field(default=None, ge=0.0, le=90.0)
    azimuth_deg: float | None = Field(default=None, ge=0.0, lt=360.0)
    date: dt.date | None = None
    solar_time_h: float | None = Field(default=None, ge=0.0, lt=24.0)

    @model_validator(mode="after")
    def _one_way_to_say_it(self) -> SunSpec:
        direct = self.elevation_deg is not None or self.azimuth_deg is not None
        by_time = self.date is not None or self.solar_time_h is not None
        if direct and by_time:
            raise ValueError("give either elevation_deg+azimuth_deg or date+solar_time_h, not both")
        if direct and (self.elevation_deg is None or self.azimuth_deg is None):
            raise ValueError("elevation_deg and azimuth_deg must be given together")
        if by_time and (self.date is None or self.solar_time_h is None):
            raise ValueError("date and solar_time_h must be given together")
        if not direct and not by_time:
            raise ValueError("give elevation_deg+azimuth_deg or date+solar_time_h")
        return self

    @property
    def is_direct(self) -> bool:
        return self.elevation_deg is not None

    @property
    def elevation_rad(self) -> float | None:
        return None if self.elevation_deg is None else math.radians(self.elevation_deg)

    @property
    def azimuth_rad(self) -> float | None:
        return None if self.azimuth_deg is None else math.radians(self.azimuth_deg)


class ChangeSpec(FrozenModel):
    """Change over time between the satellite epoch and the flight; seeded."""

    moved_cars_fraction: float = Field(default=0.0, ge=0.0, le=1.0)
    changed_houses: int = Field(default=0, ge=0, description="houses built or demolished")
    tree_growth_m: float = Field(default=0.0, ge=-5.0, le=10.0, description="canopy radius change")
    seed: int = Field(default=0, ge=0)


class GroundCondition(FrozenModel):
    """World-space half: how the ground itself looks."""

    season: Season = "summer"
    sun: SunSpec = SunSpec(date=dt.date(2025, 7, 1), solar_time_h=12.0)
    cloud_cover: float = Field(default=0.0, ge=0.0, le=1.0, description="fraction under cloud shadow")
    wetness: float = Field(default=0.0, ge=0.0, le=1.0, description="0 dry, 1 soaked roads")
    change: ChangeSpec = ChangeSpec()
    epoch_years: int = Field(
        default=0,
        ge=0,
        le=MAX_EPOCH_YEARS,
        description="years after the reference imagery: content change and another acquisition; 0 = none",
    )
    imagery: Imagery = Field(
        default="drone",
        description=(
            "what images the ground: 'orthophoto' (a survey's orthophoto on a terrain model: its own lean, "
            "resolution and, N years on, time of day and camera) or 'drone' (the flight's own camera, at the "
            "flight's date and time)"
        ),
    )

    @model_serializer(mode="wrap")
    def _omit_epoch_zero(self, handler: SerializerFunctionWrapHandler) -> Any:
        # Epoch 0 serialises exactly as the plain condition: ``+0y`` has the same ground keys,
        # manifests and condition hashes (which seed lawn grain and clouds) as the plain name.
        data = handler(self)
        if isinstance(data, dict) and self.epoch_years == 0:
            data.pop("epoch_years", None)
        return data


class ImageEffects(FrozenModel):
    """Image-space half: applied to every rendered frame, in this order."""

    exposure_ev: float = Field(default=0.0, ge=-4.0, le=4.0)
    gamma: float = Field(default=1.0, gt=0.2, le=5.0)
    white_balance_k: float = Field(default=6500.0, ge=2000.0, le=12000.0)
    haze: float = Field(default=0.0, ge=0.0, le=1.0, description="airlight blend; 1 = opaque fog")
    rain: float = Field(default=0.0, ge=0.0, le=1.0, description="streak density")
    snowfall: float = Field(default=0.0, ge=0.0, le=1.0, description="flake density")
    noise_std: float = Field(
        default=0.0, ge=0.0, le=0.5, description="Gaussian noise, fraction of full scale"
    )
    blur_px: float = Field(default=0.0, ge=0.0, le=20.0, description="defocus blur sigma in pixels")
    motion_blur: bool = Field(default=True, description="blur along the image motion from body rates")
    rolling_shutter_s: float = Field(
        default=0.0,
        ge=0.0,
        le=0.1,
        description="sensor readout time, top row to bottom row: rows see the moving scene at different times",
    )
    vignetting: float = Field(default=0.0, ge=0.0, le=1.0)
    sharpen: float = Field(
        default=0.0, ge=0.0, le=4.0, description="in-camera unsharp mask: amount over a 1 px Gaussian (0 off)"
    )
    jpeg_quality: int | None = Field(default=None, ge=5, le=100)

    @property
    def is_identity(self) -> bool:
        return (
            self.exposure_ev == 0.0
            and self.gamma == 1.0
            and self.white_balance_k == 6500.0
            and self.haze == 0.0
            and self.rain == 0.0
            and self.snowfall == 0.0
            and self.noise_std == 0.0
            and self.blur_px == 0.0
            and self.vignetting == 0.0
            and self.jpeg_quality is None
            and self.rolling_shutter_s == 0.0
            and self.sharpen == 0.0
        )


class Perturbation(FrozenModel):
    """A whole flight condition (or the reference 'satellite' condition)."""

    name: str = "custom"
    ground: GroundCondition = GroundCondition()
    image: ImageEffects = ImageEffects()
    seed: int = Field(default=0, ge=0)


# --- named presets ------------------------------------------------------------------------------

_SEASON_DATE = {
    "spring": dt.date(2025, 4, 25),
    "summer": dt.date(2025, 7, 1),
    "autumn": dt.date(2025, 10, 20),
    "winter-bare": dt.date(2025, 1, 20),
    "winter-snow": dt.date(2025, 1, 20),
}
# Local solar time. Evening is 16:00 so that the winter evening sun at 40 deg N stays near 8 deg
# above the horizon (at 16:30 it is under 3 deg: twilight, no usable shadows).
TIMES_OF_DAY: dict[str, float] = {"morning": 8.5, "noon": 12.0, "evening": 16.0}
#: The flight's own camera, as a small drone's video stream records the ground: a soft lens and
#: the stream's scaling (defocus 0.6 px), sensor noise after noise reduction (1 % of full scale),
#: in-camera sharpening (an unsharp mask of amount 1), frame compression (JPEG 85), a picture
#: profile that lifts mid-tones (encoding gamma 1.1) and an automatic white balance that errs warm
#: of the map's (5800 K), a CMOS sensor read out row by row in 30 ms (rolling shutter), and motion
#: blur from the body rates. The map's camera is the reference: a flight differs from it in all
#: of these, on every flight (docs/realism.md).
DRONE_CAMERA = ImageEffects(
    gamma=1.1,
    white_balance_k=5800.0,
    noise_std=0.01,
    blur_px=0.6,
    sharpen=1.0,
    jpeg_quality=85,
    rolling_shutter_s=0.03,
)
WEATHER: dict[str, ImageEffects] = {
    "clear": DRONE_CAMERA,
    "haze": DRONE_CAMERA.replaced(haze=0.35, white_balance_k=7200.0),
}
# Flights happen a year after the satellite epoch, on another day: every parked car moved or gone,
# the garden clutter moved, a few houses changed.
_FLIGHT_CHANGE = ChangeSpec(moved_cars_fraction=1.0, changed_houses=3, tree_growth_m=0.4, seed=1)


def _flight(season: str, time_of_day: str, weather: str) -> Perturbation:
    return Perturbation(
        name=f"{season}-{time_of_day}-{weather}",
        ground=GroundCondition(
            season=season,  # type: ignore[arg-type]
            sun=SunSpec(date=_SEASON_DATE[season], solar_time_h=TIMES_OF_DAY[time_of_day]),
            change=_FLIGHT_CHANGE,
        ),
        image=WEATHER[weather],
    )


#: The map: a summer orthophoto (with its own lean, resolution and noon shadows), a year before
#: the flights (``+Ny`` of it is another year's orthophoto of the same programme).
REFERENCE = Perturbation(
    name="reference",
    ground=GroundCondition(
        season="summer", sun=SunSpec(date=dt.date(2024, 7, 1), solar_time_h=12.0), imagery="orthophoto"
    ),
)

_EPOCH_NAME = re.compile(r"^(?P<base>.+)\+(?P<years>\d+)y$")


def split_epoch(name: str) -> tuple[str, int]:
    """(base condition name, epoch years) of ``name``: ``"summer-noon-clear+4y"`` -> (..., 4)."""
    match = _EPOCH_NAME.match(name)
    if match is None:
        return name, 0
    return match.group("base"), int(match.group("years"))


def epoch_name(base: str, years: int) -> str:
    """The condition name of ``base`` ``years`` later (the plain name for 0 years)."""
    return base if years == 0 else f"{base}+{years}y"


def with_epoch(base: Perturbation, years: int, *, name: str | None = None) -> Perturbation:
    """``base`` flown ``years`` later (see :class:`GroundCondition.epoch_years`)."""
    if not 0 <= years <= MAX_EPOCH_YEARS:
        raise ConfigError(
            f"epoch_years must be a whole number from 0 to {MAX_EPOCH_YEARS}, got {years} "
            f"(condition {base.name!r})"
        )
    base_name, base_years = split_epoch(base.name)
    return base.replaced(
        name=name if name is not None else epoch_name(base_name, base_years + years),
        ground=base.ground.replaced(epoch_years=base.ground.epoch_years + years),
    )


class ConditionCatalog(dict[str, Perturbation]):
    """The named conditions; also resolves ``<name>+<N>y`` (0 <= N <= 15) on lookup.

    Iterating lists only the named presets (an epoch variant of each would be hundreds of names);
    ``in``, ``[]`` and ``get`` accept every epoch name as well.
    """

    def _epoch_variant(self, key: object) -> Perturbation | None:
        if not isinstance(key, str):
            return None
        base, years = split_epoch(key)
        if base == key or not dict.__contains__(self, base) or years > MAX_EPOCH_YEARS:
            return None
        return with_epoch(dict.__getitem__(self, base), years, name=key)

    def __missing__(self, key: str) -> Perturbation:
        variant = self._epoch_variant(key)
        if variant is None:
            raise KeyError(key)
        return variant

    def __contains__(self, key: object) -> bool:
        return dict.__contains__(self, key) or self._epoch_variant(key) is not None

    def get(self, key: str, default: Any = None) -> Any:  # type: ignore[override]
        try:
            return self[key]
        except KeyError:
            return default


CONDITIONS: ConditionCatalog = ConditionCatalog({"reference": REFERENCE})
for _season in SEASONS:
    for _time in TIMES_OF_DAY:
        for _weather in WEATHER:
            _p = _flight(_season, _time, _weather)
            CONDITIONS[_p.name] = _p
CONDITIONS["summer-noon-clouds"] = Perturbation(
    name="summer-noon-clouds",
    ground=CONDITIONS["summer-noon-clear"].ground.replaced(cloud_cover=0.4),
)
CONDITIONS["autumn-noon-wet"] = Perturbation(
    name="autumn-noon-wet",
    ground=CONDITIONS["autumn-noon-clear"].ground.replaced(wetness=0.8, cloud_cover=0.3),
    image=DRONE_CAMERA.replaced(rain=0.3, exposure_ev=-0.5, white_balance_k=7500.0),
)
CONDITIONS["summer-noon-sensor"] = Perturbation(
    name="summer-noon-sensor",
    ground=CONDITIONS["summer-noon-clear"].ground,
    image=ImageEffects(noise_std=0.04, blur_px=1.5, jpeg_quality=40, vignetting=0.4),
)
CONDITIONS["winter-snow-noon-snowfall"] = Perturbation(
    name="winter-snow-noon-snowfall",
    ground=CONDITIONS["winter-snow-noon-clear"].ground,
    image=DRONE_CAMERA.replaced(snowfall=0.3, haze=0.2),
)
del _season, _time, _weather, _p

#: The sweep of issue 6: 4 seasons x 3 times of day x {clear, haze}.
SWEEP_SEASONS: tuple[str, ...] = ("spring", "summer", "autumn", "winter-snow")


def condition(name: str) -> Perturbation:
    """The named preset (or an epoch of one); a :class:`ConfigError` naming what is valid otherwise."""
    if name in CONDITIONS:
        return CONDITIONS[name]
    base, years = split_epoch(name)
    if base != name and base in CONDITIONS:
        raise ConfigError(
            f"condition {name!r}: epoch_years must be a whole number from 0 to {MAX_EPOCH_YEARS}, got {years}"
        )
    raise ConfigError(
        f"unknown condition {name!r}; known conditions: {', '.join(sorted(CONDITIONS))}, each also as "
        f"'<name>+<N>y' (N years later, 0 <= N <= {MAX_EPOCH_YEARS})"
    )


def epoch_condition_names(
    bases: tuple[str, ...] | list[str] = ("reference",), years: tuple[int, ...] = EPOCH_PRESETS_YEARS
) -> list[str]:
    """Names of the epoch presets of ``bases``: ``reference+1y``, ``reference+2y``, ..."""
    return [epoch_name(base, n) for base in bases for n in years]


__all__ = [
    "CONDITIONS",
    "DRONE_CAMERA",
    "EPOCH_PRESETS_YEARS",
    "MAX_EPOCH_YEARS",
    "REFERENCE",
    "SEASONS",
    "SWEEP_SEASONS",
    "TIMES_OF_DAY",
    "WEATHER",
    "ChangeSpec",
    "ConditionCatalog",
    "GroundCondition",
    "ImageEffects",
    "Imagery",
    "Perturbation",
    "Season",
    "SunSpec",
    "condition",
    "epoch_condition_names",
    "epoch_name",
    "split_epoch",
    "with_epoch",
]
