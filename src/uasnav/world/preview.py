"""The preview picture of a world: the mosaic downsampled, with the area, landmark grid and ids."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import WorldError
from uasnav.world.grid import LandmarkGrid
from uasnav.world.mosaic import Mosaic
from uasnav.world.mosaic_io import write_image_rgb

_AREA_COLOUR = (255, 230, 0)
_LANDMARK_COLOUR = (255, 40, 40)
_TEXT_COLOUR = (255, 255, 255)


def render_preview(
    mosaic: Mosaic,
    grid: LandmarkGrid,
    area_bounds_enu_m: tuple[float, float, float, float],
    *,
    max_width_px: int = 1600,
    tile_footprint_m: tuple[float, float] | None = None,
) -> NDArray[np.uint8]:
    """RGB ``uint8 [h, w, 3]``: the mosaic at most ``max_width_px`` wide with the grid drawn.

    Landmarks are red dots labelled with their ids (``r<row>c<col>``); the landmark area is a
    yellow rectangle; ``tile_footprint_m`` draws the tile of landmark 0 for scale.
    """
    width_px, height_px = mosaic.shape_px
    scale = min(1.0, max_width_px / width_px)
    out_w, out_h = max(1, round(width_px * scale)), max(1, round(height_px * scale))
    interpolation = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    image = np.ascontiguousarray(
        cv2.resize(mosaic.image_rgb, (out_w, out_h), interpolation=interpolation), np.uint8
    )
    kx, ky = out_w / width_px, out_h / height_px

    def to_px(east_m: float, north_m: float) -> tuple[int, int]:
        col, row = mosaic.pixel_from_enu(east_m, north_m)
        return (round((float(col) + 0.5) * kx - 0.5), round((float(row) + 0.5) * ky - 0.5))

    thickness = max(1, round(out_w / 800))
    e0, n0, e1, n1 = area_bounds_enu_m
    cv2.rectangle(image, to_px(e0, n1), to_px(e1, n0), _AREA_COLOUR, thickness, cv2.LINE_AA)
    if tile_footprint_m is not None:
        first = grid.landmark(0)
        fw, fh = tile_footprint_m
        cv2.rectangle(
            image,
            to_px(first.center_east_m - fw / 2, first.center_north_m + fh / 2),
            to_px(first.center_east_m + fw / 2, first.center_north_m - fh / 2),
            _TEXT_COLOUR,
            thickness,
            cv2.LINE_AA,
        )
    spacing_px = min(grid.spacing_east_m / mosaic.gsd_m * kx, grid.spacing_north_m / mosaic.gsd_m * ky)
    font_scale = float(np.clip(spacing_px / 110.0, 0.25, 1.0))
    radius = max(2, round(spacing_px / 14))
    for landmark in grid.landmarks:
        x, y = to_px(landmark.center_east_m, landmark.center_north_m)
        cv2.circle(image, (x, y), radius, _LANDMARK_COLOUR, -1, cv2.LINE_AA)
        origin = (x + radius + 1, y - radius - 1)
        # Dark outline under the label so that it reads on snow and on asphalt alike.
        cv2.putText(
            image, landmark.id, origin, cv2.FONT_HERSHEY_SIMPLEX, font_scale, (0, 0, 0), 3, cv2.LINE_AA
        )
        cv2.putText(
            image, landmark.id, origin, cv2.FONT_HERSHEY_SIMPLEX, font_scale, _TEXT_COLOUR, 1, cv2.LINE_AA
        )
    return image


#: the PNG text chunk that marks a preview as uasnav's (``Software``, right after the header), so
#: that ``uasnav world show --preview PATH --force`` replaces only a preview it wrote
PREVIEW_SOFTWARE = b"uasnav world preview"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IHDR_END = 8 + 4 + 4 + 13 + 4  # signature, then IHDR: length, type, 13 bytes, CRC


def _text_chunk(keyword: bytes, text: bytes) -> bytes:
    body = b"tEXt" + keyword + b"\0" + text
    return struct.pack(">I", len(body) - 4) + body + struct.pack(">I", zlib.crc32(body))


_MARK = _text_chunk(b"Software", PREVIEW_SOFTWARE)


def is_uasnav_preview(path: Path) -> bool:
    """Whether ``path`` is a PNG preview uasnav wrote (its mark right after the PNG header)."""
    try:
        with path.open("rb") as handle:
            head = handle.read(_IHDR_END + len(_MARK))
    except OSError:
        return False
    return head.startswith(_PNG_SIGNATURE) and head[_IHDR_END:] == _MARK


def write_preview(image_rgb: NDArray[np.uint8], path: Path) -> Path:
    """Write the preview; a ``.png`` carries the mark of :func:`is_uasnav_preview`."""
    if path.suffix.lower() != ".png":
        return write_image_rgb(image_rgb, path, png_level=3)
    bgr = cv2.cvtColor(np.ascontiguousarray(image_rgb), cv2.COLOR_RGB2BGR)
    ok, encoded = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 RGB image
        raise WorldError(f"could not encode the preview for {str(path)!r}")
    data = encoded.tobytes()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data[:_IHDR_END] + _MARK + data[_IHDR_END:])
    return path


__all__ = ["PREVIEW_SOFTWARE", "is_uasnav_preview", "render_preview", "write_preview"]
