"""Another acquisition of the same ground: how an orthophoto of another year images the block.

An epoch's ground is imaged by another flight with another camera and another processing chain
than the reference. :func:`draw_acquisition` draws its parameters (seeded by the world seed and
the year gap, magnitudes from :class:`~uasnav.world.procedural.epoch_model.AcquisitionModel`
times its strength); :func:`apply_acquisition` applies them to the rendered ground, in the order
light and processing meet them:

1. **Sun** (:func:`acquisition_sun`, used before rendering): another time of day and date
   within the flying window, so another sun azimuth and elevation and with them every shadow
   and facet shade.
2. **Geometry** (one remap): *building lean* — an orthophoto made on a bare-earth model shows
   every point at height ``h`` displaced by ``h tan(off-nadir angle)`` away from the nadir of
   the photo that imaged it: roofs and crowns leave their footprints, and the walls facing the
   camera show. The view angle varies smoothly over the block (several photos, seamlines). The
   displacement is found by ray marching the height field at 0.2 m; walls take a siding colour
   per roof colour, lit or shaded by the sun. *Misregistration* — a smooth local warp of
   tenths of a metre over tens of metres (orthorectification on another elevation model and
   other control), plus a global offset.
3. **Optics and sensor**: MTF blur (Gaussian, sigma in ground metres), camera response (gamma,
   contrast, white balance, saturation), sensor noise.
4. **Processing**: JPEG compression.

Everything is defined in metres, degrees and fractions of full scale, never in bare pixels, so an
acquisition means the same at every ground sample distance.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math

import cv2
import numpy as np

from uasnav.perturbation import SunSpec
from uasnav.world.procedural.classes import SEMANTIC_OF_MATERIAL, Material, SemanticClass
from uasnav.world.procedural.epoch_model import AcquisitionModel, BasemapModel
from uasnav.world.procedural.layout import Layout
from uasnav.world.procedural.noise import value_noise
from uasnav.world.sun import MIN_ELEVATION_DEG, SunPosition, solar_position

_STREAM = 1400
_MARCH_GSD_M = 0.2  # resolution of the lean ray march
_WALL_MIN_M = 0.6  # a ray hitting this far below the top of a roof hits its wall
#: Siding colours of walls (sRGB), one per roof colour: vinyl whites and beiges, brick, grey.
_SIDING: tuple[tuple[int, int, int], ...] = (
    (214, 210, 200),
    (196, 190, 176),
    (168, 104, 82),
    (222, 220, 214),
    (188, 186, 182),
    (150, 92, 74),
    (202, 190, 164),
    (176, 184, 190),
    (226, 218, 196),
    (206, 204, 196),
)


@dataclasses.dataclass(frozen=True)
class Acquisition:
    """One drawn acquisition (``strength`` 0 and ``imagery`` drone: nothing to apply).

    ``imagery`` ``orthophoto``: the map's programme, whose own lean (``base_lean_*``) and
    resolution (in ``blur_m``) every orthophoto of it has, plus, ``years`` on, the differences
    drawn with ``strength``. ``drone``: the flight's own camera images the ground; in the flat
    mosaic only the registration between map and flight (``misregistration_m``, ``shift_*``)
    is left, the camera's effects being the flight's image effects.
    """

    years: int
    strength: float
    seed: int
    imagery: str = "orthophoto"
    solar_time_offset_h: float = 0.0
    date_offset_days: float = 0.0
    lean_tan: float = 0.0  # tan of the off-nadir angle at the block centre
    lean_azimuth_rad: float = 0.0  # compass direction tops are displaced towards
    lean_variation: float = 0.0
    lean_wavelength_m: float = 250.0
    misregistration_m: float = 0.0  # rms of the smooth local warp
    misregistration_wavelength_m: float = 60.0
    shift_east_m: float = 0.0
    shift_north_m: float = 0.0
    gamma: float = 1.0
    contrast: float = 1.0
    white_balance_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    saturation: float = 1.0
    blur_m: float = 0.0
    noise_std: float = 0.0
    jpeg_quality: int | None = None
    base_lean_tan: float = 0.0  # the map programme's own lean (every orthophoto of it)
    base_lean_azimuth_rad: float = 0.0
    base_lean_variation: float = 0.0
    base_lean_wavelength_m: float = 250.0

    @property
    def has_geometry(self) -> bool:
        """Whether the acquisition moves anything (lean, misregistration, shift)."""
        return (
            self.lean_tan > 0.0
            or self.base_lean_tan > 0.0
            or self.misregistration_m > 0.0
            or self.shift_east_m != 0.0
            or self.shift_north_m != 0.0
        )

    @property
    def is_identity(self) -> bool:
        return not self.has_geometry and (
            self.gamma == 1.0
            and self.contrast == 1.0
            and self.white_balance_rgb == (1.0, 1.0, 1.0)
            and self.saturation == 1.0
            and self.blur_m == 0.0
            and self.noise_std == 0.0
            and self.jpeg_quality is None
        )

    def mean_lean_xy(self) -> tuple[float, float]:
        """The mean displacement (x east, y south) per metre of height, base and difference together."""
        x = (
            math.sin(self.lean_azimuth_rad) * self.lean_tan
            + math.sin(self.base_lean_azimuth_rad) * self.base_lean_tan
        )
        y = (
            -math.cos(self.lean_azimuth_rad) * self.lean_tan
            - math.cos(self.base_lean_azimuth_rad) * self.base_lean_tan
        )
        return x, y


_BASEMAP = 0xBA5E  # the stream of the map programme's own lean (the same for every orthophoto of it)


def draw_acquisition(
    seed: int,
    years: int,
    model: AcquisitionModel,
    *,
    imagery: str = "orthophoto",
    basemap: BasemapModel | None = None,
) -> Acquisition:
    """The acquisition of a ground ``years`` after the reference (deterministic in seed, years, imagery).

    ``orthophoto`` (the map, and other years' orthophotos): the programme's lean and resolution
    (``basemap``) plus, ``years`` on, the differences of ``model``; ``drone``: only the
    registration between the map and the flight (see :class:`Acquisition`).
    """
    basemap = basemap if basemap is not None else BasemapModel()
    base: dict[str, float] = {}
    base_blur = 0.0
    if imagery == "orthophoto" and basemap.lean_deg > 0.0:
        base_rng = np.random.default_rng(np.random.SeedSequence([seed, _STREAM, _BASEMAP]))
        base = {
            "base_lean_tan": math.tan(math.radians(basemap.lean_deg)),
            "base_lean_azimuth_rad": float(base_rng.uniform(0.0, 2.0 * math.pi)),
            "base_lean_variation": basemap.lean_variation,
            "base_lean_wavelength_m": basemap.lean_wavelength_m,
        }
    if imagery == "orthophoto":
        base_blur = basemap.mtf_m
    a = model.strength(years)
    if a <= 0.0:
        return Acquisition(years=years, strength=0.0, seed=seed, imagery=imagery, blur_m=base_blur, **base)  # type: ignore[arg-type]
    rng = np.random.default_rng(np.random.SeedSequence([seed, _STREAM, years]))

    # Magnitudes follow the strength; only signs and directions are drawn. (Drawn magnitudes
    # made single epochs randomly easier or harder than their neighbours: noise, not years.)
    def signed(magnitude: float) -> float:
        return float(rng.choice([-1.0, 1.0])) * magnitude

    capped = min(a, 1.5)  # the flying window bounds time and date however old the imagery
    # (The order of the draws is the calibrated one: each epoch keeps its signs and directions.)
    wb = np.exp(rng.choice([-1.0, 1.0], 3) * model.white_balance_log_sigma * a)
    wb /= wb[1]
    shift = rng.uniform(0.0, 2.0 * math.pi)
    time_offset = signed(model.solar_time_h * capped)
    date_offset = signed(model.date_days * capped)
    lean_azimuth = float(rng.uniform(0.0, 2.0 * math.pi))
    registration = {
        "misregistration_m": model.misregistration_m * a,
        "misregistration_wavelength_m": model.misregistration_wavelength_m,
        "shift_east_m": model.shift_m * a * math.sin(shift),
        "shift_north_m": model.shift_m * a * math.cos(shift),
    }
    if imagery == "drone":
        # The flight's own camera at the flight's own time: only the registration is left, the
        # map's own orthorectification error (another orthophoto adds its own to it).
        # (Its size does not grow with the years as another orthophoto's differences do: the
        # map's error is the map's; it rises to full from the first year as the rest does.)
        factor = model.drone_registration * (1.0 - math.exp(-years / model.time_constant_years)) / a
        drone = {
            key: value * factor if key != "misregistration_wavelength_m" else value
            for key, value in registration.items()
        }
        return Acquisition(years=years, strength=a, seed=seed, imagery=imagery, **drone)  # type: ignore[arg-type]
    gamma = math.exp(signed(model.gamma_log_sigma * a))
    contrast = math.exp(signed(model.contrast_log_sigma * a))
    saturation = math.exp(signed(model.saturation_log_sigma * a))
    # The programme's resolution and the difference's blur compose (Gaussians: in quadrature).
    blur = model.blur_m * a + model.blur_per_year_m * model.sensor_drift_years(years)
    return Acquisition(
        years=years,
        strength=a,
        seed=seed,
        imagery=imagery,
        solar_time_offset_h=time_offset,
        date_offset_days=date_offset,
        lean_tan=math.tan(math.radians(min(45.0, model.lean_deg * a))),
        lean_azimuth_rad=lean_azimuth,
        lean_variation=model.lean_variation,
        lean_wavelength_m=model.lean_wavelength_m,
        gamma=gamma,
        contrast=contrast,
        white_balance_rgb=(float(wb[0]), float(wb[1]), float(wb[2])),
        saturation=saturation,
        blur_m=math.hypot(base_blur, blur),
        noise_std=model.noise_std * a + model.noise_per_year * model.sensor_drift_years(years),
        jpeg_quality=max(5, min(100, round(100 - min(1.0, a) * (100 - model.jpeg_quality_min)))),
        **registration,  # type: ignore[arg-type]
        **base,  # type: ignore[arg-type]
    )


def acquisition_sun(sun: SunSpec, acquisition: Acquisition, *, latitude_deg: float) -> SunPosition:
    """The sun of ``sun`` at the acquisition's time and date (never below the base's or 8 deg)."""
    if sun.is_direct:
        assert sun.elevation_deg is not None and sun.azimuth_deg is not None  # validated by SunSpec
        base = SunPosition(math.radians(sun.elevation_deg), math.radians(sun.azimuth_deg))
        # An hour from solar noon moves the sun ~15 deg in azimuth, ~5 deg down at mid latitudes.
        d_az = math.radians(15.0 * acquisition.solar_time_offset_h)
        d_el = -math.radians(2.5 * abs(acquisition.solar_time_offset_h))
        el = max(math.radians(MIN_ELEVATION_DEG + 1.0), min(base.elevation_rad, base.elevation_rad + d_el))
        return SunPosition(el, (base.azimuth_rad + d_az) % (2.0 * math.pi))
    assert sun.date is not None and sun.solar_time_h is not None  # validated by SunSpec
    base = solar_position(sun.date, sun.solar_time_h, latitude_deg=latitude_deg)
    floor = min(base.elevation_deg, 8.0)
    date = sun.date + dt.timedelta(days=round(acquisition.date_offset_days))
    offset = acquisition.solar_time_offset_h
    for candidate in (offset, -offset, offset / 2.0, -offset / 2.0, 0.0):
        time_h = min(23.9, max(0.0, sun.solar_time_h + candidate))
        position = solar_position(date, time_h, latitude_deg=latitude_deg)
        if position.elevation_deg >= floor:
            return position
    return base


def _smooth_field(shape: tuple[int, int], wavelength_px: float, rng: np.random.Generator) -> np.ndarray:
    """float32 [H, W] unit-std noise of feature size ``wavelength_px`` (built small, upsampled)."""
    rows, cols = shape
    factor = max(1, int(wavelength_px / 8))
    small = value_noise((rows // factor + 2, cols // factor + 2), wavelength_px / factor, rng)
    return cv2.resize(small, (cols, rows), interpolation=cv2.INTER_LINEAR)[:rows, :cols]


def _lean_field(
    shape: tuple[int, int], gsd_m: float, acquisition: Acquisition, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(x east, y south) ground displacement per metre of height, float32 [H, W] each.

    The map programme's own lean (drawn from its own stream, so every orthophoto of it has the
    same) plus the acquisition's difference from it (drawn from ``rng``).
    """
    dx = math.sin(acquisition.lean_azimuth_rad) * acquisition.lean_tan
    dy = -math.cos(acquisition.lean_azimuth_rad) * acquisition.lean_tan
    wavelength = acquisition.lean_wavelength_m / gsd_m
    vary = acquisition.lean_variation * acquisition.lean_tan
    lx = _smooth_field(shape, wavelength, rng) * np.float32(vary) + np.float32(dx)
    ly = _smooth_field(shape, wavelength, rng) * np.float32(vary) + np.float32(dy)
    if acquisition.base_lean_tan > 0.0:
        base_rng = np.random.default_rng(np.random.SeedSequence([acquisition.seed, _STREAM, _BASEMAP, 1]))
        tan_base = acquisition.base_lean_tan
        wavelength = acquisition.base_lean_wavelength_m / gsd_m
        vary = acquisition.base_lean_variation * tan_base
        lx += _smooth_field(shape, wavelength, base_rng) * np.float32(vary) + np.float32(
            math.sin(acquisition.base_lean_azimuth_rad) * tan_base
        )
        ly += _smooth_field(shape, wavelength, base_rng) * np.float32(vary) - np.float32(
            math.cos(acquisition.base_lean_azimuth_rad) * tan_base
        )
    return lx, ly


def lean_heights(height_m: np.ndarray, lean_x: np.ndarray, lean_y: np.ndarray, gsd_m: float) -> np.ndarray:
    """Height ``t`` of the surface each pixel of a leaning view sees, by ray marching (float32 [H, W]).

    A pixel ``p`` of the leaning view sees the highest surface point ``x = p - lean * t`` with
    ``height(x) >= t``: where the ray from the camera through ``p`` first meets the height field
    (``t == height(x)`` on a roof or crown top, ``t < height(x)`` where it meets a wall). The
    march steps ``t`` so that the displacement grows by at most a pixel a step: ``t`` is within a
    step below the true height. ``height_m`` and ``lean_*`` (ground metres per metre of height)
    are [H, W] on a grid of ``gsd_m``.
    """
    rows, cols = height_m.shape
    top = float(height_m.max())
    reach = float(np.hypot(lean_x, lean_y).max()) * top
    if reach < 0.5 * gsd_m:
        return height_m.copy()  # a nadir view sees every surface where it stands
    steps = math.ceil(reach / gsd_m) + 1
    best_t = np.zeros_like(height_m)
    map_x, map_y = np.meshgrid(np.arange(cols, dtype=np.float32), np.arange(rows, dtype=np.float32))
    step_x = lean_x * np.float32(top / steps / gsd_m)
    step_y = lean_y * np.float32(top / steps / gsd_m)
    level = np.empty_like(height_m)
    for k in range(1, steps + 1):
        map_x -= step_x
        map_y -= step_y
        sampled = cv2.remap(height_m, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        level.fill(top * k / steps)
        np.copyto(best_t, level, where=sampled >= level)
    return best_t


def _refined_heights(
    height_m: np.ndarray, coarse_t: np.ndarray, lean_x_px: np.ndarray, lean_y_px: np.ndarray, row0: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """(seen height ``t``, wall mask) at full resolution, from the coarse march's heights.

    On the surface a pixel sees (a roof facet, a crown) ``t = height(p - lean * t)`` converges
    by iteration (the slope times the lean is far below 1), which removes the march's stair
    steps. Where it does not converge the ray meets a wall: the pixel keeps the march's height,
    and is a wall pixel when that lies clearly below the height of the column it meets.
    ``coarse_t`` and ``lean_*_px`` (displacement in pixels per metre of height) cover the rows
    from ``row0`` of ``height_m`` (a band).
    """
    rows, cols = coarse_t.shape
    grid_x = np.arange(cols, dtype=np.float32)[None, :]
    grid_y = np.arange(row0, row0 + rows, dtype=np.float32)[:, None]

    def height_seen(t: np.ndarray) -> np.ndarray:
        return cv2.remap(  # type: ignore[no-any-return]
            height_m,
            grid_x - lean_x_px * t,
            grid_y - lean_y_px * t,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )

    t = coarse_t
    for _ in range(2):
        sampled = height_seen(t)
        t = np.where(sampled > 0.5 * coarse_t, sampled, coarse_t)
    seen = height_seen(t)
    converged = np.abs(seen - t) < 0.15
    t = np.where(converged, t, coarse_t)
    seen = np.where(converged, seen, height_seen(coarse_t))
    wall = (seen - t) > _WALL_MIN_M
    return t, wall


def apply_acquisition(
    image_rgb: np.ndarray, layout: Layout, acquisition: Acquisition, sun: SunPosition
) -> np.ndarray:
    """``image_rgb`` (the rendered ground of ``layout``) as this acquisition images it (uint8 [H, W, 3])."""
    if acquisition.is_identity:
        return image_rgb
    rng = np.random.default_rng(np.random.SeedSequence([acquisition.seed, _STREAM, acquisition.years, 1]))
    g = layout.gsd_m
    image = _warp(image_rgb, layout, acquisition, sun, rng) if acquisition.has_geometry else image_rgb
    if acquisition.blur_m / g > 0.15:
        image = cv2.GaussianBlur(image, (0, 0), acquisition.blur_m / g)
    image = _camera_response(image, acquisition)
    if acquisition.noise_std > 0.0:
        _add_noise(image, acquisition.noise_std, rng)
    if acquisition.jpeg_quality is not None and acquisition.jpeg_quality < 100:
        ok, encoded = cv2.imencode(
            ".jpg", image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, acquisition.jpeg_quality]
        )
        decoded = cv2.imdecode(encoded, cv2.IMREAD_COLOR) if ok else None
        if decoded is not None:
            image = np.ascontiguousarray(decoded[..., ::-1])
    return image


_BAND_ROWS = 512  # full-resolution work in bands of rows: a few float maps of 22 Mpx would cost GBs


def _upsampled(small: np.ndarray, factor: int, rows: range, cols: int, interpolation: int) -> np.ndarray:
    """Rows ``rows`` of ``small`` upsampled ``factor`` times (pixel centres aligned), float32 [len(rows), cols]."""
    sx = (np.arange(cols, dtype=np.float32)[None, :] + np.float32(0.5)) / np.float32(factor) - np.float32(0.5)
    sy = (np.arange(rows.start, rows.stop, dtype=np.float32)[:, None] + np.float32(0.5)) / np.float32(
        factor
    ) - np.float32(0.5)
    map_x = np.broadcast_to(sx, (len(rows), cols)).astype(np.float32)
    map_y = np.broadcast_to(sy, (len(rows), cols)).astype(np.float32)
    if interpolation == cv2.INTER_NEAREST:
        map_x = np.round(map_x)
        map_y = np.round(map_y)
    return cv2.remap(small, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)  # type: ignore[no-any-return]


def _warp(
    image_rgb: np.ndarray,
    layout: Layout,
    acquisition: Acquisition,
    sun: SunPosition,
    rng: np.random.Generator,
) -> np.ndarray:
    """Lean of tall objects (with their walls) and local misregistration, as one remap.

    The ray march and the smooth fields are computed at 0.2 m; the displacement of what each
    output pixel shows (x east / y south, pixels) is the lean (upsampled nearest, so that each
    output pixel stays on one surface: no smeared roof edges) refined at full resolution, plus
    the smooth warp and the global shift (upsampled linearly).
    """
    rows, cols = layout.shape
    g = layout.gsd_m
    factor = max(1, round(_MARCH_GSD_M / g))
    small_shape = (rows // factor + 1, cols // factor + 1)
    g_small = g * factor
    lean_x, lean_y = _lean_field(small_shape, g_small, acquisition, rng)
    leans = acquisition.lean_tan > 0.0 or acquisition.base_lean_tan > 0.0
    height_full = layout.height_m
    height = cv2.resize(height_full, (small_shape[1], small_shape[0]), interpolation=cv2.INTER_NEAREST)
    t_small = lean_heights(height, lean_x, lean_y, g_small) if leans else np.zeros_like(height)
    del height
    mis = np.float32(acquisition.misregistration_m / g)
    wavelength = acquisition.misregistration_wavelength_m / g_small
    warp_x = _smooth_field(small_shape, wavelength, rng) * mis - np.float32(acquisition.shift_east_m / g)
    warp_y = _smooth_field(small_shape, wavelength, rng) * mis + np.float32(acquisition.shift_north_m / g)
    lean_x *= np.float32(1.0 / g)
    lean_y *= np.float32(1.0 / g)
    out = np.empty_like(image_rgb)
    for r0 in range(0, rows, _BAND_ROWS):
        band = range(r0, min(rows, r0 + _BAND_ROWS))
        map_x = np.arange(cols, dtype=np.float32)[None, :] - _upsampled(
            warp_x, factor, band, cols, cv2.INTER_LINEAR
        )
        map_y = np.arange(band.start, band.stop, dtype=np.float32)[:, None] - _upsampled(
            warp_y, factor, band, cols, cv2.INTER_LINEAR
        )
        wall = None
        if leans:
            lean_band_x = _upsampled(lean_x, factor, band, cols, cv2.INTER_LINEAR)
            lean_band_y = _upsampled(lean_y, factor, band, cols, cv2.INTER_LINEAR)
            t, wall = _refined_heights(
                height_full,
                _upsampled(t_small, factor, band, cols, cv2.INTER_NEAREST),
                lean_band_x,
                lean_band_y,
                r0,
            )
            map_x -= lean_band_x * t
            map_y -= lean_band_y * t
        out[band.start : band.stop] = cv2.remap(
            image_rgb, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
        )
        if wall is not None and wall.any():
            _paint_walls(out, wall, r0, layout, map_x, map_y, acquisition, sun)
    return out


def _paint_walls(
    out: np.ndarray,
    wall: np.ndarray,
    row0: int,
    layout: Layout,
    map_x: np.ndarray,
    map_y: np.ndarray,
    acquisition: Acquisition,
    sun: SunPosition,
) -> None:
    """Walls seen past the roof edges: siding of the building's roof colour, lit by the sun or not."""
    rows, cols = layout.shape
    ys, xs = np.nonzero(wall)  # in the band's maps
    src_c = np.clip(np.round(map_x[ys, xs]).astype(np.intp), 0, cols - 1)
    src_r = np.clip(np.round(map_y[ys, xs]).astype(np.intp), 0, rows - 1)
    material = layout.material[src_r, src_c]
    # A roof's wall, not a crown's side (a crown over a roof is not a wall either).
    roof = (SEMANTIC_OF_MATERIAL[material] == SemanticClass.ROOF) & (layout.canopy[src_r, src_c] == 0)
    colour_index = np.where(
        (material >= Material.ROOF_0) & (material <= Material.ROOF_9),
        material.astype(np.int32) - int(Material.ROOF_0),
        np.where(
            (material >= Material.ROOF_TRIM_0) & (material <= Material.ROOF_TRIM_9),
            material.astype(np.int32) - int(Material.ROOF_TRIM_0),
            0,
        ),
    )
    siding = np.asarray(_SIDING, dtype=np.float32)[colour_index]
    # The seen walls face the camera's nadir: against the lean. Lit when they also face the sun.
    lean_x, lean_y = acquisition.mean_lean_xy()
    norm = max(math.hypot(lean_x, lean_y), 1e-9)
    face_x, face_y = -lean_x / norm, -lean_y / norm  # (x east, y south)
    sun_x = math.sin(sun.azimuth_rad) * math.cos(sun.elevation_rad)
    sun_y = -math.cos(sun.azimuth_rad) * math.cos(sun.elevation_rad)
    light = 0.42 + 0.7 * max(0.0, face_x * sun_x + face_y * sun_y)
    shade = siding * np.float32(light) * np.float32(0.75)
    values = np.clip(shade, 0, 255).astype(np.uint8)
    out[ys[roof] + row0, xs[roof]] = values[roof]


def _camera_response(image: np.ndarray, acquisition: Acquisition) -> np.ndarray:
    """Gamma, contrast about mid grey and white balance (one LUT per channel), then saturation."""
    levels = np.arange(256, dtype=np.float64) / 255.0
    lut = np.empty((256, 1, 3), dtype=np.uint8)
    for c in range(3):
        v = levels**acquisition.gamma
        v = (v - 0.5) * acquisition.contrast + 0.5
        v *= acquisition.white_balance_rgb[c]
        lut[:, 0, c] = np.clip(np.round(v * 255.0), 0, 255)
    out = cv2.LUT(image, lut)
    if abs(acquisition.saturation - 1.0) > 1e-3:
        gray = cv2.cvtColor(out, cv2.COLOR_RGB2GRAY)
        gray3 = cv2.merge([gray, gray, gray])
        out = cv2.addWeighted(out, acquisition.saturation, gray3, 1.0 - acquisition.saturation, 0.0)
    return np.asarray(out, dtype=np.uint8)


_NOISE_ROWS = 1024


def _add_noise(image: np.ndarray, std: float, rng: np.random.Generator) -> None:
    """Gaussian sensor noise of ``std`` (fraction of full scale), in place.

    One band of :data:`_NOISE_ROWS` rows of noise is drawn and laid down band after band (its
    repeat, over 100 m at 0.1 m/px, is longer than any camera footprint): a fresh draw per
    pixel of a 22 Mpx mosaic costs more than the rest of the acquisition.
    """
    rows, cols = image.shape[:2]
    band_rows = min(rows, _NOISE_ROWS)
    noise = np.round(
        rng.standard_normal((band_rows, cols, image.shape[2]), dtype=np.float32) * np.float32(std * 255.0)
    )
    noise_i16 = noise.astype(np.int16)
    del noise
    for r0 in range(0, rows, band_rows):
        band = image[r0 : r0 + band_rows]
        noisy = cv2.add(band.astype(np.int16), noise_i16[: band.shape[0]])
        band[...] = np.clip(noisy, 0, 255).astype(np.uint8)


__all__ = ["Acquisition", "acquisition_sun", "apply_acquisition", "draw_acquisition", "lean_heights"]
