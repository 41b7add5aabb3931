"""The ``--camera`` CSV: each photo's camera, for photos whose metadata does not carry it.

Columns (a header row; any order; extra columns are ignored)::

    file,fx_px,fy_px,cx_px,cy_px,roll_deg,pitch_deg,yaw_deg,height_m[,east_m,north_m | ,lat,lon]

* ``file``: the photo's file name (or its path as given on the command line);
* ``fx_px, fy_px, cx_px, cy_px``: pinhole intrinsics for the photo as stored, pixel-centre
  convention (the centre of a W-pixel-wide image is ``(W - 1) / 2``);
* ``roll_deg, pitch_deg, yaw_deg``: the camera's gimbal angles: pitch -90 = straight down;
  yaw = the compass heading, clockwise from north, toward which the camera looks (for a nadir
  camera, where the image top points); roll about the optical axis, 0 = level;
* ``height_m``: the camera's height above the ground under it;
* optional truth: ``east_m, north_m`` (the camera's position in the world's ENU frame) or
  ``lat, lon`` (WGS84 degrees).

A bad value is a :class:`~uasnav.errors.ConfigError` naming the file, the line, the column and
the value.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from uasnav.errors import ConfigError

REQUIRED_COLUMNS = (
    "file",
    "fx_px",
    "fy_px",
    "cx_px",
    "cy_px",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "height_m",
)
TRUTH_COLUMNS = ("east_m", "north_m", "lat", "lon")
#: the CSV is read up to this size (a row per photo: a million photos is ~100 MB)
MAX_CSV_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class CameraRow:
    """One photo's camera from the CSV (angles in radians; truth NaN when not given)."""

    file: str
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    height_m: float
    east_m: float = math.nan
    north_m: float = math.nan
    latitude_deg: float = math.nan
    longitude_deg: float = math.nan
    line: int = 0


def _value(path: Path, line: int, column: str, text: str | None, *, optional: bool = False) -> float:
    if text is None or not text.strip():
        if optional:
            return math.nan
        raise ConfigError(f"{path}: line {line}: column {column} is empty; give a number")
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(
            f"{path}: line {line}: column {column} = {text.strip()!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise ConfigError(f"{path}: line {line}: column {column} = {text.strip()!r} is not a finite number")
    return value


def _check(path: Path, line: int, column: str, value: float, ok: bool, requirement: str) -> float:
    if not ok:
        raise ConfigError(f"{path}: line {line}: column {column} = {value:g}: {requirement}")
    return value


def read_camera_csv(path: str | Path) -> dict[str, CameraRow]:
    """The rows of a camera CSV by file name (module docstring)."""
    file = Path(path)
    if not file.is_file():
        raise ConfigError(f"--camera {str(path)!r} does not exist or is not a file")
    if file.stat().st_size > MAX_CSV_BYTES:
        raise ConfigError(f"--camera {str(path)!r} is over {MAX_CSV_BYTES // (1024 * 1024)} MB")
    rows: dict[str, CameraRow] = {}
    with file.open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.DictReader(handle)
        columns = [c.strip() for c in reader.fieldnames or []]
        reader.fieldnames = columns
        missing = [c for c in REQUIRED_COLUMNS if c not in columns]
        if missing:
            raise ConfigError(
                f"{file}: the camera CSV lacks columns {', '.join(missing)}; it needs {','.join(REQUIRED_COLUMNS)}"
            )
        for row in reader:
            line = reader.line_num
            name = (row.get("file") or "").strip()
            if not name:
                raise ConfigError(f"{file}: line {line}: column file is empty; give the photo's file name")
            v = {c: _value(file, line, c, row.get(c)) for c in REQUIRED_COLUMNS[1:]}
            for c in ("fx_px", "fy_px"):
                _check(file, line, c, v[c], v[c] > 0, "a focal length must be a positive number of pixels")
            for c in ("cx_px", "cy_px"):
                _check(file, line, c, v[c], v[c] >= -0.5, "the principal point lies inside the image (>= 0)")
            _check(
                file,
                line,
                "pitch_deg",
                v["pitch_deg"],
                -180.0 <= v["pitch_deg"] <= 90.0,
                "give -180..90 (-90 = down)",
            )
            _check(file, line, "roll_deg", v["roll_deg"], abs(v["roll_deg"]) <= 180.0, "give -180..180")
            _check(
                file, line, "yaw_deg", v["yaw_deg"], abs(v["yaw_deg"]) <= 360.0, "give a heading in -360..360"
            )
            _check(
                file,
                line,
                "height_m",
                v["height_m"],
                v["height_m"] > 0,
                "the camera must be above the ground",
            )
            truth = {c: _value(file, line, c, row.get(c), optional=True) for c in TRUTH_COLUMNS}
            if math.isfinite(truth["east_m"]) != math.isfinite(truth["north_m"]):
                raise ConfigError(
                    f"{file}: line {line}: east_m and north_m go together (give both or neither)"
                )
            if math.isfinite(truth["lat"]) != math.isfinite(truth["lon"]):
                raise ConfigError(f"{file}: line {line}: lat and lon go together (give both or neither)")
            if math.isfinite(truth["lat"]):
                _check(
                    file, line, "lat", truth["lat"], abs(truth["lat"]) <= 90.0, "a latitude is within +-90"
                )
                _check(
                    file, line, "lon", truth["lon"], abs(truth["lon"]) <= 180.0, "a longitude is within +-180"
                )
            if name in rows:
                raise ConfigError(f"{file}: line {line}: {name!r} has a row already (line {rows[name].line})")
            rows[name] = CameraRow(
                file=name,
                fx_px=v["fx_px"],
                fy_px=v["fy_px"],
                cx_px=v["cx_px"],
                cy_px=v["cy_px"],
                roll_rad=math.radians(v["roll_deg"]),
                pitch_rad=math.radians(v["pitch_deg"]),
                yaw_rad=math.radians(v["yaw_deg"]),
                height_m=v["height_m"],
                east_m=truth["east_m"],
                north_m=truth["north_m"],
                latitude_deg=truth["lat"],
                longitude_deg=truth["lon"],
                line=line,
            )
    return rows


def row_for(rows: dict[str, CameraRow], photo: str | Path) -> CameraRow | None:
    """The row of a photo: by its path as given, else by its file name."""
    text = str(photo)
    return rows.get(text) or rows.get(Path(text).name)


__all__ = ["REQUIRED_COLUMNS", "TRUTH_COLUMNS", "CameraRow", "read_camera_csv", "row_for"]
