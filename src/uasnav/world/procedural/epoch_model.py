"""The parameters of years of change (epochs): how often things change, how another acquisition differs.

An epoch of ``N`` years is a flight ``N`` years after the reference imagery. Two kinds of change
separate it from the reference (``uasnav.world.procedural.epochs`` and ``.acquisition``):

* **Content** (the scene itself): per-lot renovations, tree growth, removal and planting,
  construction on empty lots, parked-car turnover. Each is a Poisson process in years with a
  rate per lot (or per tree, per street metre); an event that happened by year ``N`` is in every
  later epoch, so change accumulates.
* **Acquisition** (how the ground is imaged): another camera response, sun position, off-nadir
  lean of tall objects and local misregistration of the orthophoto. Each acquisition is its
  own draw (seeded by the world seed and ``N``) with a strength :meth:`AcquisitionModel.strength`
  that is 0 at ``N = 0`` and grows with the gap: the further apart two dates, the more likely
  another sensor, another flying season window and another processing chain made them.

The defaults are calibrated against real multi-date imagery (``docs/realism.md``): rates are
round figures for a North-American suburb, scaled together by ``content_scale``; acquisition
magnitudes are physical (degrees, metres, hours), scaled together by ``acquisition_scale``.
"""

from __future__ import annotations

import hashlib
import math

from pydantic import Field

from uasnav.config import FrozenModel

#: Bump when the same parameters draw a different epoch (cached epoch mosaics are then stale).
#: 2: the map's own lean and resolution, days (cars, clutter), seasons (lawns, leaves), drone imagery.
EPOCH_MODEL_VERSION = 2


class ContentChangeModel(FrozenModel):
    """Annual rates of change of the scene (events per lot per year unless said otherwise)."""

    content_scale: float = Field(default=1.0, ge=0.0, le=10.0, description="multiplies every rate below")
    reroof_per_year: float = Field(default=0.045, ge=0.0, description="new roof covering (colour, shingles)")
    solar_per_year: float = Field(default=0.012, ge=0.0, description="solar panels added")
    extension_per_year: float = Field(default=0.012, ge=0.0, description="rear addition or sunroom")
    shed_per_year: float = Field(default=0.02, ge=0.0, description="shed built (or an old one removed)")
    pool_per_year: float = Field(default=0.008, ge=0.0, description="in-ground pool built (or filled in)")
    patio_per_year: float = Field(default=0.025, ge=0.0, description="patio or deck rebuilt")
    driveway_per_year: float = Field(default=0.04, ge=0.0, description="driveway resurfaced or widened")
    fence_per_year: float = Field(default=0.035, ge=0.0, description="fence built, replaced or removed")
    garden_per_year: float = Field(default=0.07, ge=0.0, description="lawn and beds redesigned")
    planting_per_year: float = Field(default=0.1, ge=0.0, description="young trees planted")
    construction_per_year: float = Field(default=0.08, ge=0.0, description="a vacant lot built on")
    teardown_per_year: float = Field(default=0.004, ge=0.0, description="house torn down and rebuilt")
    construction_years: float = Field(default=1.0, gt=0.0, le=5.0, description="site to finished house")
    tree_removal_per_year: float = Field(default=0.018, ge=0.0, description="per tree")
    tree_growth_scale: float = Field(default=1.0, ge=0.0, le=5.0, description="times each species' rate")
    street_patches_per_km_year: float = Field(default=4.0, ge=0.0, description="asphalt repairs")
    roof_repair_per_year: float = Field(
        default=0.03, ge=0.0, description="a patch of new shingles on one facet (storm, leak)"
    )
    marking_repaint_years: float = Field(
        default=3.0, ge=0.0, description="road markings repainted this often (0: never worn)"
    )
    court_resurface_per_year: float = Field(
        default=0.15, ge=0.0, description="a sports court resurfaced and re-marked (new colour, new lines)"
    )
    # Surfaces weather: the fine grain (below half a metre) of each kind of surface decorrelates
    # with these e-folding times (stains, cracks and sealing on paving; dirt, moss and granule
    # loss on roofs; every lawn and every crown's leaves differ from one acquisition to the next).
    paving_texture_years: float = Field(default=4.0, gt=0.0)
    roof_texture_years: float = Field(default=6.0, gt=0.0)
    lawn_texture_years: float = Field(default=1.0, gt=0.0)
    crown_texture_years: float = Field(default=1.0, gt=0.0)
    # The patterns of metres (a lawn's patches of thicker and thinner, greener and yellower grass;
    # stains on paving; the streaks of a roof) change more slowly than the grain, each at its own
    # rate (soil, shade and irrigation keep a lawn's for years; the season's own patches are
    # drawn for each day: ``SeasonModel.lawn_pattern_amplitude``).
    lawn_pattern_years: float = Field(default=6.0, gt=0.0)
    paving_pattern_years: float = Field(default=10.0, gt=0.0)
    roof_pattern_years: float = Field(default=15.0, gt=0.0)

    def rate(self, per_year: float) -> float:
        return per_year * self.content_scale


class AcquisitionModel(FrozenModel):
    """How another year's orthophoto differs from the reference's (magnitudes at strength 1)."""

    acquisition_scale: float = Field(default=0.5, ge=0.0, le=10.0, description="multiplies the strength")
    time_constant_years: float = Field(
        default=0.35, gt=0.0, le=50.0, description="strength rises as 1 - exp(-N / this)"
    )
    drift_per_year: float = Field(default=0.075, ge=0.0, le=1.0, description="plus this much per year")
    solar_time_h: float = Field(default=2.0, ge=0.0, le=6.0, description="acquisition time off the base's")
    date_days: float = Field(default=30.0, ge=0.0, le=120.0, description="acquisition date off the base's")
    lean_deg: float = Field(default=8.0, ge=0.0, le=30.0, description="off-nadir view angle of the mosaic")
    lean_variation: float = Field(
        default=0.5, ge=0.0, le=2.0, description="spatial variation of the lean (seamlines), relative"
    )
    lean_wavelength_m: float = Field(default=250.0, gt=0.0)
    misregistration_m: float = Field(default=0.5, ge=0.0, le=20.0, description="rms of the local warp")
    misregistration_wavelength_m: float = Field(default=60.0, gt=0.0)
    shift_m: float = Field(default=1.0, ge=0.0, le=50.0, description="global offset of the mosaic")
    drone_registration: float = Field(
        default=0.5,
        ge=0.0,
        le=2.0,
        description="a drone flight's misregistration and shift against the map, relative to another "
        "orthophoto's at strength 1: the map's own orthorectification error, not two (at most 1/sqrt 2; "
        "0.5 chosen: its effect is inside the noise of 12 frames at drone scale, docs/realism.md), "
        "full from the first year, not growing with the gap",
    )
    gamma_log_sigma: float = Field(default=0.15, ge=0.0, le=2.0, description="|log gamma| at strength 1")
    white_balance_log_sigma: float = Field(default=0.06, ge=0.0, le=1.0, description="|log gain| per channel")
    saturation_log_sigma: float = Field(default=0.2, ge=0.0, le=2.0, description="|log saturation|")
    contrast_log_sigma: float = Field(default=0.12, ge=0.0, le=2.0, description="|log contrast|")
    blur_m: float = Field(default=0.06, ge=0.0, le=2.0, description="MTF blur sigma in ground metres")
    noise_std: float = Field(default=0.01, ge=0.0, le=0.2, description="fraction of full scale")
    # Sensor generations: imagery further apart in time than one generation of cameras comes from
    # cameras further apart in resolution and noise, on top of the per-date differences above
    # (not scaled by the strength).
    sensor_generation_years: float = Field(default=3.0, ge=0.0, le=15.0, description="no sensor drift within")
    blur_per_year_m: float = Field(
        default=0.034, ge=0.0, le=0.2, description="more MTF blur per year of gap beyond a generation"
    )
    noise_per_year: float = Field(
        default=0.004, ge=0.0, le=0.02, description="more noise per year of gap beyond a generation"
    )

    def sensor_drift_years(self, years: int) -> float:
        """Years of the gap beyond one sensor generation."""
        return max(0.0, years - self.sensor_generation_years)

    jpeg_quality_min: int = Field(default=60, ge=5, le=100, description="JPEG quality at strength 1")

    def strength(self, years: int) -> float:
        """0 at the reference's own acquisition, rising with the year gap."""
        if years <= 0:
            return 0.0
        rise = 1.0 - math.exp(-years / self.time_constant_years)
        return self.acquisition_scale * (rise + self.drift_per_year * years)


class BasemapModel(FrozenModel):
    """How the map itself was imaged: an aerial orthophoto programme, orthorectified on a terrain model.

    The map is not a true orthophoto: every point ``h`` metres up is shown ``h tan(view angle)``
    away from the nadir of the photo that imaged it (roofs off their footprints, the walls facing
    the camera visible), and its optics and resampling resolve less than its pixel size. Another
    year's orthophoto of the same programme (``reference+Ny``) has the same lean and resolution
    plus the differences of :class:`AcquisitionModel`; a drone flight has neither.
    """

    lean_deg: float = Field(
        default=5.0,
        ge=0.0,
        le=30.0,
        description="view angle off nadir at the block centre (large-format frames)",
    )
    lean_variation: float = Field(
        default=0.5, ge=0.0, le=2.0, description="spatial variation of the lean (seamlines), relative"
    )
    lean_wavelength_m: float = Field(default=250.0, gt=0.0)
    mtf_m: float = Field(
        default=0.1,
        ge=0.0,
        le=2.0,
        description="optics and resampling blur, sigma in ground metres (0.1: about 0.25 m resolved)",
    )


class DayModel(FrozenModel):
    """What differs from one day to the next, whatever the years: parked cars and garden clutter.

    Every acquisition (the map's, a flight's, another year's orthophoto) is its own day: every
    parked car moved or gone (``uasnav.world.procedural.cars.repark_offset_m``), and the clutter of
    yards, curbs and roofs drawn afresh (``uasnav.world.procedural.clutter``). Fractions are of
    houses (lots with a house) on a given day, for a North-American suburb.
    """

    cars_moved_fraction: float = Field(
        default=1.0,
        ge=0.0,
        le=1.0,
        description="of the map's parked cars, not where they stood (another day)",
    )
    trampoline_fraction: float = Field(default=0.12, ge=0.0, le=1.0, description="houses owning one")
    ownership_years: float = Field(default=6.0, gt=0.0, description="a trampoline is kept this long")
    patio_set_fraction: float = Field(default=0.6, ge=0.0, le=1.0, description="a table and chairs out")
    umbrella_fraction: float = Field(default=0.45, ge=0.0, le=1.0, description="of the sets: umbrella open")
    lawn_chairs_fraction: float = Field(default=0.15, ge=0.0, le=1.0, description="chairs on the lawn")
    lounger_fraction: float = Field(default=0.6, ge=0.0, le=1.0, description="of the pools: loungers out")
    play_fraction: float = Field(default=0.12, ge=0.0, le=1.0, description="a slide or playhouse")
    bins_per_house: int = Field(default=2, ge=0, le=4)
    bins_at_curb_fraction: float = Field(default=0.2, ge=0.0, le=1.0, description="collection day")
    tarp_fraction: float = Field(default=0.004, ge=0.0, le=1.0, description="a blue tarp on a damaged roof")


class SeasonModel(FrozenModel):
    """The state of living surfaces on the day of an acquisition, by season.

    Lawns: each lot's lawn is watered or dormant (``lawn_dry_fraction``: how much of the lawn
    area reads straw-coloured, by season), with worn bare patches; deciduous crowns in autumn
    keep ``autumn_leaf_fraction`` of their leaves (the ground and the limbs show through the
    rest) and the fallen leaves cover ``leaf_litter_cover`` of lawns, paving and gutters under
    and downwind of them; the drawing is seeded by the whole condition (its day).
    """

    lawn_dry_fraction: dict[str, float] = Field(
        default={"spring": 0.05, "summer": 0.3, "autumn": 0.2, "winter-bare": 0.0, "winter-snow": 0.0}
    )
    lawn_dry_wavelength_m: float = Field(default=22.0, gt=0.0, description="a lot's lawn, or half of it")
    lawn_pattern_amplitude: dict[str, float] = Field(
        default={"spring": 0.06, "summer": 0.03, "autumn": 0.1, "winter-bare": 0.06, "winter-snow": 0.0},
        description="relative brightness of the day's patches of metres on lawns, by season",
    )
    edge_overgrowth_m: dict[str, float] = Field(
        default={"spring": 0.12, "summer": 0.15, "autumn": 0.2, "winter-bare": 0.1, "winter-snow": 0.0},
        description="how far grass grows over paved edges on the day (ragged), by season",
    )
    bare_patch_fraction: float = Field(default=0.04, ge=0.0, le=0.5, description="of lawn: worn to soil")
    autumn_leaf_fraction: float = Field(default=0.65, ge=0.0, le=1.0, description="leaves left on a crown")
    leaf_litter_cover: float = Field(default=0.55, ge=0.0, le=1.0, description="under and near crowns")
    leaf_litter_reach_m: float = Field(default=6.0, gt=0.0, description="how far leaves blow beyond crowns")


class EpochModel(FrozenModel):
    """Everything that decides an epoch (with the world seed and the year gap), and how the map
    itself, any day and any season differ (``basemap``, ``day``, ``season``)."""

    content: ContentChangeModel = ContentChangeModel()
    acquisition: AcquisitionModel = AcquisitionModel()
    basemap: BasemapModel = BasemapModel()
    day: DayModel = DayModel()
    season: SeasonModel = SeasonModel()

    def key(self) -> str:
        """A short stable hash of the parameters and the model version (cache keys)."""
        text = f"{EPOCH_MODEL_VERSION}:{self.model_dump_json()}"
        return hashlib.sha256(text.encode()).hexdigest()[:12]


#: The calibrated model (docs/realism.md).
DEFAULT_EPOCH_MODEL = EpochModel()

__all__ = [
    "DEFAULT_EPOCH_MODEL",
    "EPOCH_MODEL_VERSION",
    "AcquisitionModel",
    "BasemapModel",
    "ContentChangeModel",
    "DayModel",
    "EpochModel",
    "SeasonModel",
]
