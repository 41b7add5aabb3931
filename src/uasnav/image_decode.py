"""The one decode cap: every image and mosaic uasnav reads is sized from its header before it is decoded.

A 74-byte PNG may declare 100 000 x 100 000 pixels, an empty tiled GeoTIFF of 442 KB 60 000 x
60 000: decoding either allocates tens of gigabytes (issue 18). So every decode site (mosaic
and tile files, XYZ tiles, camera frames, the simulator's ground textures, GeoTIFFs through
rasterio) goes through this module, which reads the width and height from the header (PNG
``IHDR``, JPEG ``SOF``, TIFF/BigTIFF ``ImageWidth``/``ImageLength`` tags, BMP, WebP, PNM) and
refuses an image over the cap with one line, before anything is allocated. A file of any other
format is refused too: its size cannot be known before decoding.

The cap is :data:`DEFAULT_MAX_IMAGE_PIXELS` (200 megapixels, 600 MB as RGB: a 14 000 x 14 000
mosaic), configurable with the environment variable ``UASNAV_MAX_IMAGE_PIXELS`` (a whole number of
pixels). Rasters that uasnav derives (a world's mosaic from its area and ``gsd_m``, landmark
tiles) are held to the same cap when the spec is validated (``world/spec.py``).
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from uasnav.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

MAX_IMAGE_PIXELS_ENV = "UASNAV_MAX_IMAGE_PIXELS"
#: the default decode cap (pixels): 200 MP, 600 MB as 8-bit RGB
DEFAULT_MAX_IMAGE_PIXELS = 200_000_000
#: the formats whose header this module reads (anything else is refused)
KNOWN_FORMATS = "PNG, JPEG, TIFF, BMP, WebP or PNM"
#: JPEG start-of-frame markers (baseline, extended, progressive, lossless, arithmetic)
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
_JPEG_STANDALONE = {0x01, *range(0xD0, 0xD9)}
_TIFF_WIDTH, _TIFF_LENGTH = 256, 257
_TIFF_DOUBLE = 12
#: at most this many values of one DOUBLE tag are read (a GeoTIFF's tie points: 6 per point)
_MAX_DOUBLE_VALUES = 6 * 64
#: at most this many JPEG segments or TIFF entries are read before giving up on a header
_MAX_HEADER_STEPS = 4096


def max_image_pixels() -> int:
    """The decode cap in pixels: ``$UASNAV_MAX_IMAGE_PIXELS``, else :data:`DEFAULT_MAX_IMAGE_PIXELS`."""
    text = os.environ.get(MAX_IMAGE_PIXELS_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_IMAGE_PIXELS
    if not text.isdigit() or int(text) < 1:
        raise ConfigError(f"{MAX_IMAGE_PIXELS_ENV}={text!r} must be a whole number of pixels >= 1")
    return int(text)


def check_pixels(
    width: int, height: int, *, what: str, max_pixels: int | None = None, fix: str = "use a smaller image"
) -> None:
    """ConfigError when a ``width`` x ``height`` raster is over the cap (or not a positive size)."""
    cap = max_image_pixels() if max_pixels is None else max_pixels
    if width < 1 or height < 1:
        raise ConfigError(f"{what} declares {width} x {height} px, not an image size")
    if width * height > cap:
        raise ConfigError(
            f"{what} is {width} x {height} px ({width * height / 1e6:.0f} MP), over the decode limit of "
            f"{cap / 1e6:g} MP; {fix}, or raise {MAX_IMAGE_PIXELS_ENV} if the memory is there"
        )


# --- headers -------------------------------------------------------------------------------------


def _read_exact(stream: IO[bytes], count: int) -> bytes:
    data = stream.read(count)
    if len(data) != count:
        raise EOFError
    return data


def _png_size(stream: IO[bytes]) -> tuple[int, int]:
    stream.seek(8)
    length, kind = struct.unpack(">I4s", _read_exact(stream, 8))
    if kind != b"IHDR" or length < 8:
        raise EOFError
    width, height = struct.unpack(">II", _read_exact(stream, 8))
    return width, height


def _jpeg_size(stream: IO[bytes]) -> tuple[int, int]:
    stream.seek(2)
    for _ in range(_MAX_HEADER_STEPS):
        byte = _read_exact(stream, 1)
        if byte != b"\xff":
            continue  # entropy-coded data or padding between segments
        marker = _read_exact(stream, 1)[0]
        while marker == 0xFF:  # fill bytes
            marker = _read_exact(stream, 1)[0]
        if marker in _JPEG_STANDALONE or marker == 0x00:
            continue
        if marker == 0xD9:  # end of image before any frame
            raise EOFError
        (length,) = struct.unpack(">H", _read_exact(stream, 2))
        if length < 2:
            raise EOFError
        if marker in _JPEG_SOF:
            _precision, height, width = struct.unpack(">BHH", _read_exact(stream, 5))
            return width, height
        stream.seek(length - 2, io.SEEK_CUR)
    raise EOFError


def _tiff_entries(stream: IO[bytes]) -> Iterator[tuple[str, int, int, int, bytes]]:
    """The first IFD's entries of a TIFF or BigTIFF: (byte order, tag, type, count, value field)."""
    stream.seek(0)
    head = _read_exact(stream, 4)
    order = "<" if head[:2] == b"II" else ">"
    (version,) = struct.unpack(order + "H", head[2:])
    if version == 42:
        (offset,) = struct.unpack(order + "I", _read_exact(stream, 4))
        count_fmt, entry_fmt, entry_size = "H", "HHI4s", 12
    elif version == 43:  # BigTIFF
        _bytesize, _zero, offset = struct.unpack(order + "HHQ", _read_exact(stream, 12))
        count_fmt, entry_fmt, entry_size = "Q", "HHQ8s", 20
    else:
        raise EOFError
    stream.seek(offset)
    (count,) = struct.unpack(order + count_fmt, _read_exact(stream, struct.calcsize(count_fmt)))
    for _ in range(min(count, _MAX_HEADER_STEPS)):
        tag, kind, values, field = struct.unpack(order + entry_fmt, _read_exact(stream, entry_size))
        yield order, tag, kind, values, field


def _tiff_size(stream: IO[bytes]) -> tuple[int, int]:
    found: dict[int, int] = {}
    for order, tag, kind, _values, value in _tiff_entries(stream):
        if tag in (_TIFF_WIDTH, _TIFF_LENGTH):
            if kind == 3:  # SHORT
                found[tag] = struct.unpack(order + "H", value[:2])[0]
            elif kind == 4:  # LONG
                found[tag] = struct.unpack(order + "I", value[:4])[0]
            elif kind == 16:  # LONG8 (BigTIFF)
                found[tag] = struct.unpack(order + "Q", value[:8])[0]
        if len(found) == 2:
            return found[_TIFF_WIDTH], found[_TIFF_LENGTH]
    raise EOFError


def tiff_double_tags(
    path: str | Path, tags: Collection[int], *, max_values: int = _MAX_DOUBLE_VALUES
) -> dict[int, tuple[float, ...]]:
    """The values of the DOUBLE-typed ``tags`` of a TIFF's first IFD (GeoTIFF's ModelPixelScale,
    ModelTiepoint, ModelTransformation), read from the header without decoding anything: at most
    ``max_values`` of each. Tags that are absent or not DOUBLE are left out; a file that is not a
    readable TIFF gives ``{}`` (whoever opens it next says why)."""
    found: dict[int, tuple[float, ...]] = {}
    try:
        with open(path, "rb") as stream:
            head = stream.read(4)
            if head not in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
                return {}
            big = head[2:] in (b"+\x00", b"\x00+")
            wanted = [e for e in _tiff_entries(stream) if e[1] in tags and e[2] == _TIFF_DOUBLE]
            for order, tag, _kind, values, field in wanted:
                count = min(values, max_values)
                if values * 8 <= len(field):  # inline: BigTIFF's 8-byte field holds one double
                    data = field[: 8 * count]
                else:
                    (offset,) = struct.unpack(order + ("Q" if big else "I"), field)
                    stream.seek(offset)
                    data = _read_exact(stream, 8 * count)
                found[tag] = struct.unpack(f"{order}{count}d", data)
    except (EOFError, struct.error, OSError, ValueError):
        return {}
    return found


def _bmp_size(stream: IO[bytes]) -> tuple[int, int]:
    stream.seek(14)
    (header_size,) = struct.unpack("<I", _read_exact(stream, 4))
    if header_size == 12:  # OS/2 BITMAPCOREHEADER
        width, height = struct.unpack("<HH", _read_exact(stream, 4))
    else:
        width, height = struct.unpack("<ii", _read_exact(stream, 8))
    return abs(width), abs(height)


def _webp_size(stream: IO[bytes]) -> tuple[int, int]:
    stream.seek(12)
    kind = _read_exact(stream, 4)
    stream.seek(20)
    body = _read_exact(stream, 10)
    if kind == b"VP8X":
        width = 1 + int.from_bytes(body[4:7], "little")
        height = 1 + int.from_bytes(body[7:10], "little")
        return width, height
    if kind == b"VP8L":
        bits = int.from_bytes(body[1:5], "little")
        return 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)
    if kind == b"VP8 ":
        width, height = struct.unpack("<HH", body[6:10])
        return width & 0x3FFF, height & 0x3FFF
    raise EOFError


def _pnm_size(stream: IO[bytes]) -> tuple[int, int]:
    stream.seek(2)
    text = stream.read(1024)
    tokens: list[int] = []
    for line in text.split(b"\n"):
        for token in line.split(b"#", 1)[0].split():
            if not token.isdigit():
                raise EOFError
            tokens.append(int(token))
            if len(tokens) == 2:
                return tokens[0], tokens[1]
    raise EOFError


def _reader(head: bytes) -> Any:
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return _png_size
    if head.startswith(b"\xff\xd8"):
        return _jpeg_size
    if head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return _tiff_size
    if head.startswith(b"BM"):
        return _bmp_size
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return _webp_size
    if head[:1] == b"P" and head[1:2] in b"123456" and head[1:2] != b"":
        return _pnm_size
    return None


def header_size(stream: IO[bytes]) -> tuple[int, int] | None:
    """(width, height) declared by an image's header, or None (an unknown format or a broken header)."""
    stream.seek(0)
    reader = _reader(stream.read(16))
    if reader is None:
        return None
    try:
        return reader(stream)  # type: ignore[no-any-return]
    except (EOFError, struct.error, OSError, ValueError):
        return None


def check_image_header(
    source: bytes | str | Path, *, what: str | None = None, max_pixels: int | None = None
) -> tuple[int, int]:
    """(width, height) of an encoded image (bytes or a file), checked against the cap; ConfigError otherwise."""
    if isinstance(source, bytes | bytearray | memoryview):
        label = what or "the image"
        size = header_size(io.BytesIO(bytes(source)))
    else:
        label = what or f"image {str(source)!r}"
        try:
            with open(source, "rb") as handle:
                size = header_size(handle)
        except OSError as error:
            raise ConfigError(f"cannot read {label}: {error.strerror or error}") from None
    if size is None:
        raise ConfigError(
            f"{label} is not a readable {KNOWN_FORMATS} image (its size must be known before it is decoded)"
        )
    check_pixels(*size, what=label, max_pixels=max_pixels)
    return size


def read_image(
    path: str | Path, flags: int | None = None, *, max_pixels: int | None = None
) -> NDArray[Any] | None:
    """``cv2.imread`` after the header check (ConfigError over the cap); None when it is not an image
    whose size can be read (never decoded then) or OpenCV cannot decode it."""
    import cv2

    try:
        with open(path, "rb") as handle:
            size = header_size(handle)
    except OSError:
        return None
    if size is None:
        return None
    check_pixels(*size, what=f"image {str(path)!r}", max_pixels=max_pixels)
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED if flags is None else flags)  # type: ignore[no-any-return]


def decode_image(
    data: bytes, flags: int | None = None, *, what: str = "the image", max_pixels: int | None = None
) -> NDArray[np.uint8] | None:
    """``cv2.imdecode`` after the header check (ConfigError over the cap); None when it is not an image
    whose size can be read (never decoded then) or OpenCV cannot decode it."""
    import cv2
    import numpy as np

    size = header_size(io.BytesIO(data))
    if size is None:
        return None
    check_pixels(*size, what=what, max_pixels=max_pixels)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR if flags is None else flags)
    return None if image is None else np.asarray(image, dtype=np.uint8)


__all__ = [
    "DEFAULT_MAX_IMAGE_PIXELS",
    "MAX_IMAGE_PIXELS_ENV",
    "check_image_header",
    "check_pixels",
    "decode_image",
    "header_size",
    "max_image_pixels",
    "read_image",
    "tiff_double_tags",
]
