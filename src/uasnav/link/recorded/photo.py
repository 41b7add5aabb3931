"""A photo file: its pixels (size-capped before decoding) and the camera its metadata describes.

Sources (docs/real-drone.md, "Try it on your own photos and logs"; the reference notes in
``reference/photo-and-log-formats.md``):

* **EXIF** (Pillow reads the header without decoding the pixels): the image size, the focal
  length in pixels from ``FocalLength`` and ``FocalPlaneXResolution`` / ``...ResolutionUnit``, or
  from ``FocalLengthIn35mmFilm`` (``f_px = f35 / 36 * max(W, H)``, the 36 mm frame width over the
  larger side), and GPS (D/M/S rationals with their ``Ref`` letters; S and W negative).
* **DJI XMP** (``drone-dji``, matched by prefix, attributes or elements, ``num/den`` fractions
  accepted): ``CalibratedFocalLength`` and ``CalibratedOpticalCenterX/Y`` (pixels; preferred
  over EXIF), ``DewarpData`` (``date;fx,fy,cx,cy,...``, cx/cy from the image centre),
  ``GimbalRollDegree/PitchDegree/YawDegree`` (pitch -90 = straight down, yaw clockwise from north),
  ``RelativeAltitude`` (metres above the take-off point), ``GpsLatitude/GpsLongitude`` (also
  ``GpsLongtitude`` and ``Latitude/Longitude``).

The XMP packet is not parsed as XML: the values are taken by pattern from the packet's text, so
a hostile packet cannot expand entities and an odd one still gives what it holds.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError

logger = logging.getLogger(__name__)

#: photos above this many pixels are refused before decoding (a 100 MP sensor is 11648 x 8736)
MAX_PHOTO_PIXELS = 120_000_000
#: photo files above this many bytes are refused before reading
MAX_PHOTO_BYTES = 256 * 1024 * 1024
#: the XMP packet is read up to this many bytes (the standard packet lives in one 64 KiB APP1 segment)
MAX_XMP_BYTES = 1024 * 1024

_EXIF_IFD = 0x8769
_GPS_IFD = 0x8825
_TAG_FOCAL_LENGTH = 37386
_TAG_FOCAL_35MM = 41989
_TAG_FOCAL_PLANE_X_RES = 41486
_TAG_FOCAL_PLANE_Y_RES = 41487
_TAG_FOCAL_PLANE_UNIT = 41488
_TAG_EXIF_WIDTH = 40962
_TAG_EXIF_HEIGHT = 40963
_TAG_MAKE = 271
_TAG_MODEL = 272
#: FocalPlaneResolutionUnit -> millimetres per unit (2 inch, 3 cm, 4 mm, 5 um)
_MM_PER_UNIT = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}


@dataclass(frozen=True)
class PhotoMetadata:
    """What a photo's metadata says about its camera; NaN / None where it says nothing.

    ``fx_px, fy_px, cx_px, cy_px`` are for the image as stored (``width_px`` x ``height_px``,
    pixel-centre convention: the image centre is ``((W - 1) / 2, (H - 1) / 2)``), ``focal_source``
    names where the focal length came from. Gimbal angles in radians (gimbal convention of
    :mod:`uasnav.frames`); ``relative_altitude_m`` above the take-off point; GPS in degrees.
    """

    path: str
    width_px: int
    height_px: int
    make: str = ""
    model: str = ""
    fx_px: float = math.nan
    fy_px: float = math.nan
    cx_px: float = math.nan
    cy_px: float = math.nan
    focal_source: str = ""
    gimbal_roll_rad: float = math.nan
    gimbal_pitch_rad: float = math.nan
    gimbal_yaw_rad: float = math.nan
    relative_altitude_m: float = math.nan
    latitude_deg: float = math.nan
    longitude_deg: float = math.nan
    gps_source: str = ""
    xmp: dict[str, str] = field(default_factory=dict, compare=False, repr=False)

    @property
    def has_intrinsics(self) -> bool:
        return math.isfinite(self.fx_px) and math.isfinite(self.fy_px)

    @property
    def has_attitude(self) -> bool:
        return math.isfinite(self.gimbal_pitch_rad)

    @property
    def has_gps(self) -> bool:
        return math.isfinite(self.latitude_deg) and math.isfinite(self.longitude_deg)


def _check_file(path: Path, max_bytes: int) -> None:
    if not path.is_file():
        raise ConfigError(f"photo {str(path)!r} does not exist or is not a file")
    size = path.stat().st_size
    if size > max_bytes:
        raise ConfigError(
            f"photo {str(path)!r} is {size / 1e6:.0f} MB, over the {max_bytes / 1e6:.0f} MB limit"
        )


def _open_header(path: Path) -> Any:
    """The Pillow image of ``path``, header only (pixels are not decoded)."""
    from PIL import Image, UnidentifiedImageError

    try:
        return Image.open(path)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise ConfigError(
            f"photo {str(path)!r} is not an image this tool reads (JPEG, PNG, TIFF): {error}"
        ) from None


def photo_size_px(
    path: str | Path, *, max_pixels: int = MAX_PHOTO_PIXELS, max_bytes: int = MAX_PHOTO_BYTES
) -> tuple[int, int]:
    """(width, height) from the file's header, refused above ``max_pixels`` (nothing decoded)."""
    file = Path(path)
    _check_file(file, max_bytes)
    with _open_header(file) as image:
        width, height = image.size
    if width < 2 or height < 2 or width * height > max_pixels:
        raise ConfigError(
            f"photo {str(file)!r} is {width}x{height} px; this tool reads photos of 2x2 up to {max_pixels / 1e6:.0f} MP"
        )
    return int(width), int(height)


def decode_photo(
    path: str | Path,
    *,
    reduce: int = 1,
    max_pixels: int = MAX_PHOTO_PIXELS,
    max_bytes: int = MAX_PHOTO_BYTES,
) -> NDArray[np.uint8]:
    """The photo's pixels, ``uint8 [H, W, 3]`` BGR, in the sensor's orientation (EXIF rotation is
    not applied: the camera model describes the sensor's pixel grid).

    The size is read from the header and capped first. ``reduce`` (1, 2, 4 or 8) decodes a JPEG
    at that fraction of its size directly (libjpeg's scaled decoding: a 20 MP photo at 1/4 costs
    a fraction of the full decode); other formats are decoded and then averaged down.
    """
    if reduce not in (1, 2, 4, 8):
        raise ConfigError(f"reduce must be 1, 2, 4 or 8, got {reduce!r}")
    width, height = photo_size_px(path, max_pixels=max_pixels, max_bytes=max_bytes)
    flags = (
        cv2.IMREAD_IGNORE_ORIENTATION
        | {
            1: cv2.IMREAD_COLOR,
            2: cv2.IMREAD_REDUCED_COLOR_2,
            4: cv2.IMREAD_REDUCED_COLOR_4,
            8: cv2.IMREAD_REDUCED_COLOR_8,
        }[reduce]
    )
    image = cv2.imread(str(path), flags)
    if image is None:
        raise ConfigError(f"photo {str(path)!r} could not be decoded (a damaged or unsupported file)")
    expected = (math.ceil(width / reduce), math.ceil(height / reduce))
    if (image.shape[1], image.shape[0]) != expected:
        image = cv2.resize(image, expected, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(image, dtype=np.uint8)


# --- metadata ------------------------------------------------------------------------------------


def _rational(value: Any) -> float:
    """A float from an EXIF value (int, float, Pillow IFDRational or a (num, den) pair)."""
    try:
        if isinstance(value, tuple) and len(value) == 2:
            return float(value[0]) / float(value[1]) if float(value[1]) else math.nan
        return float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return math.nan


def _dms(value: Any, ref: Any) -> float:
    """Degrees from EXIF GPS D/M/S rationals and their N/S/E/W reference."""
    try:
        degrees, minutes, seconds = (_rational(v) for v in value)
    except (TypeError, ValueError):
        return math.nan
    result = degrees + minutes / 60.0 + seconds / 3600.0
    if isinstance(ref, bytes):
        ref = ref.decode("ascii", "replace")
    return -result if str(ref).strip().upper() in ("S", "W") else result


_XMP_START = b"<x:xmpmeta"
_XMP_END = b"</x:xmpmeta>"
_ATTRIBUTE = re.compile(r"\bdrone-dji:(\w+)\s*=\s*(['\"])(.*?)\2", re.S)
_ELEMENT = re.compile(r"<drone-dji:(\w+)\s*>(.*?)</drone-dji:\1\s*>", re.S)


def xmp_packet(path: str | Path, *, max_bytes: int = MAX_XMP_BYTES, info_xmp: bytes | None = None) -> str:
    """The photo's XMP packet as text ('' without one): from Pillow's ``info['xmp']`` or, failing
    that, the first ``<x:xmpmeta ... </x:xmpmeta>`` in the file's first ``max_bytes``."""
    data = info_xmp
    if not data:
        with Path(path).open("rb") as handle:
            head = handle.read(max_bytes)
        start = head.find(_XMP_START)
        end = head.find(_XMP_END, start + 1) if start >= 0 else -1
        if start < 0 or end < 0:
            return ""
        data = head[start : end + len(_XMP_END)]
    return data[:max_bytes].decode("utf-8", "replace")


def dji_tags(packet: str) -> dict[str, str]:
    """Every ``drone-dji:Name`` value of an XMP packet (attributes and elements), by ``Name``."""
    tags: dict[str, str] = {}
    for name, _, value in _ATTRIBUTE.findall(packet):
        tags.setdefault(name, value.strip())
    for name, value in _ELEMENT.findall(packet):
        tags.setdefault(name, re.sub(r"<[^>]*>", "", value).strip())
    return tags


def _number(text: str | None) -> float:
    """A float from an XMP value: ``+48.30``, ``-90.0``, ``3/2``; NaN for anything else."""
    if text is None:
        return math.nan
    text = text.strip()
    try:
        if "/" in text:
            num, den = text.split("/", 1)
            return float(num) / float(den) if float(den) else math.nan
        return float(text)
    except ValueError:
        return math.nan


def _first(tags: dict[str, str], *names: str) -> float:
    for name in names:
        value = _number(tags.get(name))
        if math.isfinite(value):
            return value
    return math.nan


def read_photo_metadata(path: str | Path, *, max_bytes: int = MAX_PHOTO_BYTES) -> PhotoMetadata:
    """The camera a photo's EXIF and DJI XMP describe (module docstring); nothing is decoded."""
    file = Path(path)
    width, height = photo_size_px(file, max_bytes=max_bytes)
    with _open_header(file) as image:
        exif = image.getexif()
        exif_ifd = dict(exif.get_ifd(_EXIF_IFD)) if exif else {}
        gps_ifd = dict(exif.get_ifd(_GPS_IFD)) if exif else {}
        info_xmp = image.info.get("xmp") if isinstance(image.info.get("xmp"), bytes) else None
        make = str(exif.get(_TAG_MAKE, "")).strip("\x00 ") if exif else ""
        model = str(exif.get(_TAG_MODEL, "")).strip("\x00 ") if exif else ""
    tags = dji_tags(xmp_packet(file, info_xmp=info_xmp))
    values: dict[str, Any] = {"make": make, "model": model, "xmp": tags}
    values.update(_intrinsics(tags, exif_ifd, width, height))
    for key, name in (("gimbal_roll_rad", "GimbalRollDegree"), ("gimbal_pitch_rad", "GimbalPitchDegree")):
        values[key] = math.radians(_first(tags, name))
    values["gimbal_yaw_rad"] = math.radians(_first(tags, "GimbalYawDegree"))
    values["relative_altitude_m"] = _first(tags, "RelativeAltitude")
    lat = _first(tags, "GpsLatitude", "Latitude")
    lon = _first(tags, "GpsLongitude", "GpsLongtitude", "Longitude")
    if math.isfinite(lat) and math.isfinite(lon):
        values.update(latitude_deg=lat, longitude_deg=lon, gps_source="xmp")
    elif gps_ifd:
        lat, lon = _dms(gps_ifd.get(2), gps_ifd.get(1)), _dms(gps_ifd.get(4), gps_ifd.get(3))
        if math.isfinite(lat) and math.isfinite(lon):
            values.update(latitude_deg=lat, longitude_deg=lon, gps_source="exif")
    for key in ("latitude_deg", "longitude_deg"):
        limit = 90.0 if key == "latitude_deg" else 180.0
        if key in values and not abs(values[key]) <= limit:
            raise ConfigError(f"photo {str(file)!r}: GPS {key} {values[key]!r} is out of range")
    return PhotoMetadata(str(file), width, height, **values)


def _intrinsics(tags: dict[str, str], exif_ifd: dict[int, Any], width: int, height: int) -> dict[str, Any]:
    """fx, fy, cx, cy (pixels of the stored image) and where they came from, or nothing."""
    centre = ((width - 1) / 2.0, (height - 1) / 2.0)
    # Calibrations are for the sensor's full resolution; a resized JPEG scales them.
    exif_width = _rational(exif_ifd.get(_TAG_EXIF_WIDTH))
    scale = width / exif_width if math.isfinite(exif_width) and exif_width > 0 else 1.0
    dewarp = tags.get("DewarpData", "")
    if dewarp:
        numbers = [_number(v) for v in dewarp.split(";")[-1].split(",")]
        if (
            len(numbers) >= 4
            and all(math.isfinite(v) for v in numbers[:4])
            and numbers[0] > 0
            and numbers[1] > 0
        ):
            fx, fy, dcx, dcy = (v * scale for v in numbers[:4])
            return {
                "fx_px": fx,
                "fy_px": fy,
                "cx_px": centre[0] + dcx,
                "cy_px": centre[1] + dcy,
                "focal_source": "xmp DewarpData",
            }
    calibrated = _number(tags.get("CalibratedFocalLength"))
    if math.isfinite(calibrated) and calibrated > 0:
        cx = _number(tags.get("CalibratedOpticalCenterX"))
        cy = _number(tags.get("CalibratedOpticalCenterY"))
        return {
            "fx_px": calibrated * scale,
            "fy_px": calibrated * scale,
            "cx_px": cx * scale if math.isfinite(cx) else centre[0],
            "cy_px": cy * scale if math.isfinite(cy) else centre[1],
            "focal_source": "xmp CalibratedFocalLength",
        }
    focal_mm = _rational(exif_ifd.get(_TAG_FOCAL_LENGTH))
    resolution = _rational(exif_ifd.get(_TAG_FOCAL_PLANE_X_RES))
    if not (math.isfinite(resolution) and resolution > 0):
        resolution = _rational(exif_ifd.get(_TAG_FOCAL_PLANE_Y_RES))
    unit = _MM_PER_UNIT.get(int(_rational(exif_ifd.get(_TAG_FOCAL_PLANE_UNIT, 2)) or 2))
    if math.isfinite(focal_mm) and focal_mm > 0 and math.isfinite(resolution) and resolution > 0 and unit:
        fx = focal_mm * resolution / unit * scale
        return {
            "fx_px": fx,
            "fy_px": fx,
            "cx_px": centre[0],
            "cy_px": centre[1],
            "focal_source": "exif focal plane",
        }
    focal_35 = _rational(exif_ifd.get(_TAG_FOCAL_35MM))
    if math.isfinite(focal_35) and focal_35 > 0:
        fx = focal_35 / 36.0 * max(width, height)
        return {
            "fx_px": fx,
            "fy_px": fx,
            "cx_px": centre[0],
            "cy_px": centre[1],
            "focal_source": "exif 35 mm equivalent",
        }
    return {}


__all__ = [
    "MAX_PHOTO_BYTES",
    "MAX_PHOTO_PIXELS",
    "PhotoMetadata",
    "decode_photo",
    "dji_tags",
    "photo_size_px",
    "read_photo_metadata",
    "xmp_packet",
]
