"""Each photo's camera (intrinsics, attitude, height) and truth, from its metadata or the ``--camera`` CSV.

A row of the CSV wins over the photo's metadata (it is the user's own calibration); without a
row, the metadata must give the focal length, the gimbal pitch and the height (DJI's
``RelativeAltitude``, which is above the take-off point: right over flat ground that starts at
the take-off's height). Every photo is checked before any is processed, so a missing camera
stops the run with one line naming the photo and what it lacks, before results are written.

Truth: the CSV's ``east_m, north_m`` (the world's ENU) or ``lat, lon``, else the photo's GPS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from uasnav.errors import ConfigError
from uasnav.frames import GeoReference, rotation_from_gimbal_angles
from uasnav.link.recorded.camera_csv import REQUIRED_COLUMNS, CameraRow, row_for
from uasnav.link.recorded.photo import PhotoMetadata, read_photo_metadata
from uasnav.vision.rectified import CameraView
from uasnav.vision.rectify import PinholeCamera

#: photo file suffixes a folder is scanned for
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff")


@dataclass(frozen=True)
class PhotoCamera:
    """A photo with its camera (for the photo's full size) and its truth (world ENU, NaN if none)."""

    path: Path
    view: CameraView
    source: str
    truth_east_m: float = math.nan
    truth_north_m: float = math.nan
    truth_source: str = ""

    @property
    def has_truth(self) -> bool:
        return math.isfinite(self.truth_east_m) and math.isfinite(self.truth_north_m)


def photos_in(folder: str | Path) -> list[Path]:
    """The photos of a folder (by suffix, sorted by name); a ConfigError when there are none."""
    root = Path(folder)
    if not root.is_dir():
        raise ConfigError(f"{str(folder)!r} is not a folder of photos")
    photos = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in PHOTO_SUFFIXES)
    if not photos:
        raise ConfigError(f"{str(folder)!r} holds no photos ({', '.join(PHOTO_SUFFIXES)})")
    return photos


def _from_row(path: Path, row: CameraRow, meta: PhotoMetadata) -> CameraView:
    camera = PinholeCamera(meta.width_px, meta.height_px, row.fx_px, row.fy_px, row.cx_px, row.cy_px)
    rotation = rotation_from_gimbal_angles(row.roll_rad, row.pitch_rad, row.yaw_rad)
    return CameraView(camera, rotation, row.height_m, heading_known=True)


def _from_metadata(path: Path, meta: PhotoMetadata) -> CameraView:
    missing = []
    if not meta.has_intrinsics:
        missing.append(
            "a focal length (EXIF FocalLength with FocalPlaneXResolution, FocalLengthIn35mmFilm, or DJI calibration)"
        )
    if not meta.has_attitude:
        missing.append("the gimbal pitch (DJI XMP GimbalPitchDegree)")
    if not (math.isfinite(meta.relative_altitude_m) and meta.relative_altitude_m > 0):
        missing.append("the height (DJI XMP RelativeAltitude > 0)")
    if missing:
        raise ConfigError(
            f"photo {str(path)!r}: its metadata lacks {'; '.join(missing)}; give it a row in --camera CSV "
            f"(columns {','.join(REQUIRED_COLUMNS)})"
        )
    roll = meta.gimbal_roll_rad if math.isfinite(meta.gimbal_roll_rad) else 0.0
    heading_known = math.isfinite(meta.gimbal_yaw_rad)
    yaw = meta.gimbal_yaw_rad if heading_known else 0.0
    try:
        camera = PinholeCamera(meta.width_px, meta.height_px, meta.fx_px, meta.fy_px, meta.cx_px, meta.cy_px)
    except Exception as error:
        raise ConfigError(f"photo {str(path)!r}: its metadata gives an impossible camera: {error}") from None
    return CameraView(
        camera,
        rotation_from_gimbal_angles(roll, meta.gimbal_pitch_rad, yaw),
        meta.relative_altitude_m,
        heading_known,
    )


def photo_cameras(
    photos: list[Path], rows: dict[str, CameraRow] | None, georef: GeoReference
) -> list[PhotoCamera]:
    """Every photo's camera and truth (module docstring); ConfigError on the first that has none."""
    cameras = []
    for path in photos:
        meta = read_photo_metadata(path)
        row = row_for(rows, path) if rows else None
        if row is not None:
            view = _from_row(path, row, meta)
            source = f"--camera line {row.line}"
        else:
            view = _from_metadata(path, meta)
            source = f"metadata ({meta.focal_source})"
        east = north = math.nan
        truth = ""
        if row is not None and math.isfinite(row.east_m):
            east, north, truth = row.east_m, row.north_m, "csv east/north"
        elif row is not None and math.isfinite(row.latitude_deg):
            east, north, _ = (float(v) for v in georef.enu_from_geodetic(row.latitude_deg, row.longitude_deg))
            truth = "csv lat/lon"
        elif meta.has_gps:
            east, north, _ = (
                float(v) for v in georef.enu_from_geodetic(meta.latitude_deg, meta.longitude_deg)
            )
            truth = f"photo GPS ({meta.gps_source})"
        cameras.append(PhotoCamera(path, view, source, east, north, truth))
    return cameras


def unmatched_rows(photos: list[Path], rows: dict[str, CameraRow]) -> list[str]:
    """CSV rows that name none of the photos (a typo would otherwise pass silently)."""
    names = {p.name for p in photos} | {str(p) for p in photos}
    return [name for name in rows if name not in names]


def decode_reduction(view: CameraView, target_gsd_m: float) -> int:
    """The JPEG decode reduction (1, 2, 4, 8) that still samples the view's GSD at least 1.5x finer:
    a 20 MP photo from 96 m is 2.7 cm/px, and the 15 cm/px view needs a quarter of it."""
    finest_m = view.height_m / max(view.camera.fx_px, view.camera.fy_px)
    for reduce in (8, 4, 2):
        if finest_m * reduce * 1.5 <= target_gsd_m:
            return reduce
    return 1


__all__ = [
    "PHOTO_SUFFIXES",
    "PhotoCamera",
    "decode_reduction",
    "photo_cameras",
    "photos_in",
    "unmatched_rows",
]
