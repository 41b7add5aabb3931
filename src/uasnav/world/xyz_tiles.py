"""Fetch imagery from an XYZ (slippy-map) tile service and stitch it into a georeferenced mosaic.

This is how a user reproduces the paper's "satellite images from Google Maps" for their own area
with whatever provider they are licensed to use.

* **URL template**: ``{z}``, ``{x}``, ``{y}`` are required; ``{s}`` picks a subdomain (round-robin
  over ``subdomains``); ``{apikey}`` is replaced by the API key, or the key is appended as the
  query parameter ``api_key_param``. The key never appears in errors, logs or the cache path.
* **Geometry**: tiles are Web Mercator (EPSG:3857), ``tile_size_px`` square, y growing south. The
  stitched tiles are resampled onto a **north-up local ENU grid** centred on the bounding box
  (the world's ENU frame), at ``gsd_m`` (default: the native Web Mercator ground resolution at the
  box's centre latitude, ``2 pi R cos(lat) / (tile_size * 2^z)``). Resampling makes the pixels
  square on the ground and the frame the same as every other mosaic; area averaging is used
  when the requested GSD is coarser than the tiles.
* **Networking**: a thread pool of ``max_workers``, a global rate limit (request starts at most
  ``rate_limit_per_s`` per second), retries with exponential backoff on HTTP 5xx/429, timeouts
  and connection errors (``Retry-After`` honoured, capped), a :class:`WorldError` naming the tile
  URL and status on any other 4xx, and a monotonic deadline on the whole fetch.
* **Cache**: raw tile bytes under ``cache_dir/<hash of the template>/<z>/<x>/<y>.tile``; a cached
  tile is never requested again.
"""

from __future__ import annotations

import hashlib
import io
import logging
import math
import os
import re
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator, model_validator

from uasnav import __version__
from uasnav.config import FrozenModel
from uasnav.errors import ConfigError, WorldError
from uasnav.frames import GeoReference
from uasnav.image_decode import check_pixels, header_size
from uasnav.world.georef import FloatArray, MosaicGeoref
from uasnav.world.mosaic import Mosaic
from uasnav.world.reproject import north_up_grid, resample_to_enu

logger = logging.getLogger(__name__)

#: WGS84 semi-major axis, the sphere radius of Web Mercator.
EARTH_RADIUS_M = 6378137.0
MAX_MERCATOR_LATITUDE_DEG = 85.05112878
#: the only URL schemes tiles are fetched over (a local file is a mosaic: ``--mosaic FILE``)
TILE_SCHEMES = ("http", "https")


class BoundingBox(FrozenModel):
    """A latitude/longitude box in WGS84 degrees (south < north, west < east; no antimeridian)."""

    south_deg: float = Field(ge=-MAX_MERCATOR_LATITUDE_DEG, le=MAX_MERCATOR_LATITUDE_DEG)
    west_deg: float = Field(ge=-180.0, le=180.0)
    north_deg: float = Field(ge=-MAX_MERCATOR_LATITUDE_DEG, le=MAX_MERCATOR_LATITUDE_DEG)
    east_deg: float = Field(ge=-180.0, le=180.0)

    @model_validator(mode="after")
    def _ordered(self) -> BoundingBox:
        if not (self.south_deg < self.north_deg and self.west_deg < self.east_deg):
            raise ValueError(
                f"bbox must have south < north and west < east, got S={self.south_deg} W={self.west_deg} "
                f"N={self.north_deg} E={self.east_deg}"
            )
        return self

    @classmethod
    def parse(cls, text: str) -> BoundingBox:
        """``"S,W,N,E"`` in degrees."""
        parts = [p.strip() for p in text.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != 4:
            raise ConfigError(
                f"bbox {text!r} must be four numbers S,W,N,E in degrees, e.g. 39.998,-83.024,40.002,-83.016"
            )
        from uasnav.config import validate_mapping

        return validate_mapping(
            cls,
            {"south_deg": values[0], "west_deg": values[1], "north_deg": values[2], "east_deg": values[3]},
            source=f"bbox {text!r}",
        )

    @property
    def center_deg(self) -> tuple[float, float]:
        """(latitude, longitude) of the box's centre."""
        return ((self.south_deg + self.north_deg) / 2.0, (self.west_deg + self.east_deg) / 2.0)


class TileSource(FrozenModel):
    """An XYZ tile service."""

    url_template: str
    subdomains: tuple[str, ...] = ("a", "b", "c")
    api_key: str | None = None
    api_key_param: str | None = Field(
        default=None, description="query parameter for the key, if not {apikey}"
    )
    attribution: str = ""
    tile_size_px: int = Field(default=256, ge=64, le=1024)
    min_zoom: int = Field(default=0, ge=0, le=30)
    max_zoom: int = Field(default=22, ge=0, le=30)
    user_agent: str = f"uasnav/{__version__}"

    @field_validator("url_template")
    @classmethod
    def _has_xyz(cls, value: str) -> str:
        bad = sorted({f"{ord(c):#04x}" for c in value if ord(c) < 0x20 or ord(c) == 0x7F or c.isspace()})
        if bad:
            raise ValueError(
                f"URL template {value!r} holds whitespace or control characters ({', '.join(bad)}); "
                "give one URL, percent-encoded"
            )
        sample = value.replace("{z}", "0").replace("{x}", "0").replace("{y}", "0")
        sample = sample.replace("{s}", "a").replace("{apikey}", "key")
        try:
            parts = urllib.parse.urlsplit(sample)
        except ValueError as error:
            raise ValueError(f"URL template {value!r} is not a URL: {error}") from None
        if parts.scheme.lower() not in TILE_SCHEMES or not parts.hostname:
            raise ValueError(
                f"URL template {value!r} must be an http:// or https:// URL with a host (got scheme "
                f"{parts.scheme or 'none'!r}); local imagery goes through --mosaic FILE"
            )
        missing = [k for k in ("{z}", "{x}", "{y}") if k not in value]
        if missing:
            raise ValueError(
                f"URL template {value!r} lacks {', '.join(missing)}; e.g. https://tile.example/{{z}}/{{x}}/{{y}}.png"
            )
        unknown = set(re.findall(r"\{(\w+)\}", value)) - {"z", "x", "y", "s", "apikey"}
        if unknown:
            raise ValueError(
                f"URL template {value!r} has unknown placeholders {sorted(unknown)}; use {{z}} {{x}} {{y}} {{s}} {{apikey}}"
            )
        return value

    @field_validator("api_key", "api_key_param", "user_agent")
    @classmethod
    def _one_line(cls, value: str | None) -> str | None:
        if value is not None and any(ord(c) < 0x20 or ord(c) == 0x7F for c in value):
            raise ValueError("must hold no control characters (CR, LF, ...)")
        return value

    @model_validator(mode="after")
    def _key_and_subdomains(self) -> TileSource:
        if "{apikey}" in self.url_template and not self.api_key:
            raise ValueError("the URL template has {apikey} but no api_key was given")
        if "{s}" in self.url_template and not self.subdomains:
            raise ValueError("the URL template has {s} but subdomains is empty")
        return self

    def url(self, z: int, x: int, y: int) -> str:
        subdomain = self.subdomains[(x + y) % len(self.subdomains)] if self.subdomains else ""
        url = self.url_template.replace("{z}", str(z)).replace("{x}", str(x)).replace("{y}", str(y))
        url = url.replace("{s}", subdomain).replace("{apikey}", self.api_key or "")
        if self.api_key and self.api_key_param:
            sep = "&" if urllib.parse.urlsplit(url).query else "?"
            url = f"{url}{sep}{urllib.parse.urlencode({self.api_key_param: self.api_key})}"
        return url

    def redact(self, text: str) -> str:
        """``text`` with the API key replaced by ``***``."""
        if not self.api_key:
            return text
        return text.replace(self.api_key, "***").replace(urllib.parse.quote(self.api_key), "***")

    def cache_key(self) -> str:
        """A stable folder name for this service (the key is not part of it)."""
        text = f"{self.url_template}|{self.api_key_param}|{self.tile_size_px}"
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class FetchSettings(FrozenModel):
    """How politely and patiently to fetch."""

    max_workers: int = Field(default=4, ge=1, le=32)
    rate_limit_per_s: float = Field(default=10.0, gt=0.0, le=1000.0)
    max_retries: int = Field(default=4, ge=0, le=10)
    backoff_initial_s: float = Field(default=0.5, ge=0.0, le=60.0)
    backoff_max_s: float = Field(default=8.0, ge=0.0, le=300.0)
    timeout_s: float = Field(default=10.0, gt=0.0, le=300.0)
    deadline_s: float = Field(default=600.0, gt=0.0, le=86400.0, description="whole fetch")
    max_tiles: int = Field(default=4096, ge=1, le=1_000_000)
    #: the largest tile body read (a 1024 px PNG is a few MB); a longer body is refused, not buffered
    max_tile_bytes: int = Field(default=8 << 20, ge=1024, le=256 << 20)
    cache_dir: Path | None = None


@dataclass
class FetchStats:
    """What a fetcher did (cumulative over its life)."""

    tiles: int = 0
    requests: int = 0
    cache_hits: int = 0
    retries: int = 0


# --- Web Mercator ----------------------------------------------------------------------------


def mercator_pixel_from_latlon(
    latitude_deg: FloatArray | float, longitude_deg: FloatArray | float, zoom: int, tile_size_px: int = 256
) -> tuple[FloatArray, FloatArray]:
    """Global Web Mercator pixel coordinates at ``zoom``, measured from the world's top-left *corner*."""
    world_px = tile_size_px * 2.0**zoom
    lat = np.radians(
        np.clip(np.asarray(latitude_deg, np.float64), -MAX_MERCATOR_LATITUDE_DEG, MAX_MERCATOR_LATITUDE_DEG)
    )
    x = (np.asarray(longitude_deg, np.float64) + 180.0) / 360.0 * world_px
    y = (1.0 - np.arcsinh(np.tan(lat)) / math.pi) / 2.0 * world_px
    return x, y


def latlon_from_mercator_pixel(
    x: FloatArray | float, y: FloatArray | float, zoom: int, tile_size_px: int = 256
) -> tuple[FloatArray, FloatArray]:
    """Inverse of :func:`mercator_pixel_from_latlon`: (latitude_deg, longitude_deg)."""
    world_px = tile_size_px * 2.0**zoom
    lon = np.asarray(x, np.float64) / world_px * 360.0 - 180.0
    lat = np.degrees(np.arctan(np.sinh(math.pi * (1.0 - 2.0 * np.asarray(y, np.float64) / world_px))))
    return lat, lon


def native_gsd_m(latitude_deg: float, zoom: int, tile_size_px: int = 256) -> float:
    """Ground metres per Web Mercator pixel at a latitude."""
    return 2.0 * math.pi * EARTH_RADIUS_M * math.cos(math.radians(latitude_deg)) / (tile_size_px * 2.0**zoom)


def tile_range(bbox: BoundingBox, zoom: int, tile_size_px: int = 256) -> tuple[int, int, int, int]:
    """Inclusive tile index range (x_min, y_min, x_max, y_max) covering the box."""
    x0, y0 = mercator_pixel_from_latlon(bbox.north_deg, bbox.west_deg, zoom, tile_size_px)
    x1, y1 = mercator_pixel_from_latlon(bbox.south_deg, bbox.east_deg, zoom, tile_size_px)
    n = 2**zoom - 1
    return (
        min(max(int(x0 // tile_size_px), 0), n),
        min(max(int(y0 // tile_size_px), 0), n),
        min(max(int(x1 // tile_size_px), 0), n),
        min(max(int(y1 // tile_size_px), 0), n),
    )


# --- fetching --------------------------------------------------------------------------------


class _HttpOnlyRedirects(urllib.request.HTTPRedirectHandler):
    """Redirects are followed to http(s) URLs only (never to ``file:`` or ``ftp:``)."""

    def redirect_request(
        self, req: urllib.request.Request, fp: Any, code: int, msg: str, headers: Any, newurl: str
    ) -> Any:
        if urllib.parse.urlsplit(newurl).scheme.lower() not in TILE_SCHEMES:
            raise WorldError(f"tile {req.full_url} redirects to {newurl!r}, which is not http(s)")
        return super().redirect_request(req, fp, code, msg, headers, newurl)


# Only the http(s) handlers (and proxies from the environment): no file:, ftp: or data: URL is
# ever opened; UnknownHandler refuses any other scheme.
_OPENER = urllib.request.OpenerDirector()
for _handler in (
    urllib.request.ProxyHandler(),
    urllib.request.UnknownHandler(),
    urllib.request.HTTPHandler(),
    urllib.request.HTTPSHandler(),
    urllib.request.HTTPDefaultErrorHandler(),
    _HttpOnlyRedirects(),
    urllib.request.HTTPErrorProcessor(),
):
    _OPENER.add_handler(_handler)


def _bounded_body(response: Any, max_bytes: int, shown: str) -> bytes:
    """The body, read in chunks and refused once it passes ``max_bytes`` (never buffered whole)."""
    length = response.headers.get("Content-Length") if response.headers else None
    if length is not None and length.strip().isdigit() and int(length) > max_bytes:
        raise WorldError(f"tile {shown} is {int(length)} bytes, over max_tile_bytes={max_bytes}")
    chunks: list[bytes] = []
    total = 0
    while True:
        chunk = response.read(min(1 << 16, max_bytes + 1 - total))
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)
        total += len(chunk)
        if total > max_bytes:
            raise WorldError(
                f"tile {shown} is over max_tile_bytes={max_bytes} bytes; is the URL template right?"
            )


class _RateLimiter:
    """Spaces request starts at least ``1 / rate`` apart across threads."""

    def __init__(self, rate_per_s: float) -> None:
        self._interval_s = 1.0 / rate_per_s
        self._next_s = time.monotonic()
        self._lock = threading.Lock()

    def wait(self) -> None:
        with self._lock:
            now = time.monotonic()
            start = max(now, self._next_s)
            self._next_s = start + self._interval_s
        if start > now:
            time.sleep(start - now)


class TileFetcher:
    """Fetches, caches and stitches tiles of one :class:`TileSource` (thread-safe)."""

    def __init__(self, source: TileSource, settings: FetchSettings | None = None) -> None:
        self.source = source
        self.settings = settings or FetchSettings()
        self.stats = FetchStats()
        self._stats_lock = threading.Lock()
        self._limiter = _RateLimiter(self.settings.rate_limit_per_s)

    def _cache_path(self, z: int, x: int, y: int) -> Path | None:
        if self.settings.cache_dir is None:
            return None
        return Path(self.settings.cache_dir) / self.source.cache_key() / str(z) / str(x) / f"{y}.tile"

    def _count(self, **increments: int) -> None:
        with self._stats_lock:
            for name, value in increments.items():
                setattr(self.stats, name, getattr(self.stats, name) + value)

    def tile_bytes(self, z: int, x: int, y: int, *, deadline_s: float | None = None) -> bytes:
        """The encoded tile ``z/x/y``, from the cache or the service (with retries)."""
        cache = self._cache_path(z, x, y)
        if cache is not None and cache.is_file():
            self._count(cache_hits=1)
            return cache.read_bytes()
        data = self._download(z, x, y, deadline_s=deadline_s)
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            tmp = cache.with_name(f".{cache.name}.{os.getpid()}.{threading.get_ident()}.tmp")
            tmp.write_bytes(data)
            os.replace(tmp, cache)  # atomic: a concurrent reader never sees half a tile
        return data

    def _download(self, z: int, x: int, y: int, *, deadline_s: float | None) -> bytes:
        s = self.settings
        url = self.source.url(z, x, y)
        shown = self.source.redact(url)
        request = urllib.request.Request(url, headers={"User-Agent": self.source.user_agent})
        last_problem = ""
        for attempt in range(s.max_retries + 1):
            if deadline_s is not None and time.monotonic() > deadline_s:
                raise WorldError(
                    f"tile fetch ran past its deadline of {s.deadline_s:g} s at {shown} ({last_problem})"
                )
            if attempt > 0:
                self._count(retries=1)
            self._limiter.wait()
            self._count(requests=1)
            retry_after_s: float | None = None
            try:
                with _OPENER.open(request, timeout=s.timeout_s) as response:
                    return _bounded_body(response, s.max_tile_bytes, shown)
            except urllib.error.HTTPError as error:
                status = error.code
                error.close()
                if status == 429 or 500 <= status < 600:
                    last_problem = f"HTTP {status}"
                    header = error.headers.get("Retry-After") if error.headers else None
                    if header is not None and header.strip().isdigit():
                        retry_after_s = float(header.strip())
                else:
                    raise WorldError(
                        f"tile {shown} -> HTTP {status} {error.reason}; check the URL template, zoom "
                        f"{z} (service range {self.source.min_zoom}..{self.source.max_zoom}) and API key"
                    ) from None
            except TimeoutError as error:
                last_problem = f"timed out after {s.timeout_s:g} s ({error})"
            except (urllib.error.URLError, ConnectionError) as error:
                reason = getattr(error, "reason", error)
                if isinstance(reason, TimeoutError):
                    last_problem = f"timed out after {s.timeout_s:g} s"
                else:
                    last_problem = f"connection failed: {self.source.redact(str(reason))}"
            if attempt < s.max_retries:
                delay = min(s.backoff_max_s, s.backoff_initial_s * 2.0**attempt)
                if retry_after_s is not None:
                    delay = min(s.backoff_max_s, max(delay, retry_after_s))
                logger.info("tile %s: %s; retry %d in %.2f s", shown, last_problem, attempt + 1, delay)
                if deadline_s is not None:
                    delay = min(delay, max(0.0, deadline_s - time.monotonic()))
                time.sleep(delay)
        raise WorldError(f"tile {shown} failed after {s.max_retries + 1} attempts: {last_problem}")

    def tile_rgb(self, z: int, x: int, y: int, *, deadline_s: float | None = None) -> NDArray[np.uint8]:
        """The decoded tile, RGB ``uint8 [T, T, 3]``."""
        data = self.tile_bytes(z, x, y, deadline_s=deadline_s)
        shown = self.source.redact(self.source.url(z, x, y))
        t = self.source.tile_size_px
        size = header_size(io.BytesIO(data))
        if size is not None and size != (t, t):  # sized from its header, before decoding
            raise WorldError(f"tile {shown} is {size[0]}x{size[1]} px, expected {t}x{t}; set tile_size_px")
        image = None if size is None else cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            cache = self._cache_path(z, x, y)
            if cache is not None:
                cache.unlink(missing_ok=True)
            raise WorldError(f"tile {shown} is not an image ({len(data)} bytes); is the URL template right?")
        if image.shape[:2] != (t, t):
            raise WorldError(
                f"tile {shown} is {image.shape[1]}x{image.shape[0]} px, expected {t}x{t}; set tile_size_px"
            )
        self._count(tiles=1)
        return np.ascontiguousarray(image[:, :, ::-1])

    def stitch(self, bbox: BoundingBox, zoom: int) -> tuple[NDArray[np.uint8], tuple[int, int]]:
        """All tiles covering ``bbox`` stitched, ``uint8 [rows*T, cols*T, 3]``, and the (x, y) of the first tile."""
        src = self.source
        if not (src.min_zoom <= zoom <= src.max_zoom):
            raise ConfigError(f"zoom {zoom} is outside the service's range {src.min_zoom}..{src.max_zoom}")
        x_min, y_min, x_max, y_max = tile_range(bbox, zoom, src.tile_size_px)
        count = (x_max - x_min + 1) * (y_max - y_min + 1)
        if count > self.settings.max_tiles:
            raise ConfigError(
                f"bbox at zoom {zoom} needs {count} tiles, more than max_tiles={self.settings.max_tiles}; "
                "use a smaller box or a lower zoom"
            )
        t = src.tile_size_px
        check_pixels(
            (x_max - x_min + 1) * t,
            (y_max - y_min + 1) * t,
            what=f"the {count} tiles of the bbox at zoom {zoom}",
        )
        canvas = np.zeros(((y_max - y_min + 1) * t, (x_max - x_min + 1) * t, 3), np.uint8)
        deadline = time.monotonic() + self.settings.deadline_s
        jobs = [(x, y) for y in range(y_min, y_max + 1) for x in range(x_min, x_max + 1)]

        def fetch(job: tuple[int, int]) -> None:
            x, y = job
            tile = self.tile_rgb(zoom, x, y, deadline_s=deadline)
            canvas[(y - y_min) * t : (y - y_min + 1) * t, (x - x_min) * t : (x - x_min + 1) * t] = tile

        with ThreadPoolExecutor(max_workers=min(self.settings.max_workers, len(jobs))) as pool:
            futures = [pool.submit(fetch, job) for job in jobs]
            try:
                for future in futures:
                    future.result()
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
        return canvas, (x_min, y_min)

    def mosaic(
        self,
        bbox: BoundingBox,
        zoom: int,
        *,
        gsd_m: float | None = None,
        origin: GeoReference | None = None,
        target: tuple[MosaicGeoref, tuple[int, int]] | None = None,
    ) -> Mosaic:
        """The box as a north-up local-ENU mosaic (module docstring); origin defaults to the box centre.

        ``target`` (a north-up local-ENU georeference and its (W, H)) resamples the tiles straight
        onto a given grid, e.g. a world's, instead of the largest ENU rectangle inside the box
        (then ``gsd_m`` and ``origin`` are the target's). It should lie inside the box: only the
        box's tiles are fetched and anything else is black.
        """
        lat_c, _ = bbox.center_deg
        t = self.source.tile_size_px
        source_gsd = native_gsd_m(lat_c, zoom, t)
        if target is None:
            lat_c, lon_c = bbox.center_deg
            origin = origin or GeoReference(lat_c, lon_c)
            gsd = source_gsd if gsd_m is None else float(gsd_m)
            if not (math.isfinite(gsd) and gsd > 0):
                raise ConfigError(f"gsd_m must be positive metres per pixel, got {gsd_m!r}")
            target = north_up_grid(origin, bbox_bounds_enu_m(bbox, origin), gsd)
        georef, size_px = target
        canvas, (x0, y0) = self.stitch(bbox, zoom)

        def canvas_pixel_from_latlon(lat: FloatArray, lon: FloatArray) -> tuple[FloatArray, FloatArray]:
            gx, gy = mercator_pixel_from_latlon(lat, lon, zoom, t)
            # Corner coordinates -> pixel-centre coordinates of the canvas.
            return gx - x0 * t - 0.5, gy - y0 * t - 0.5

        image = resample_to_enu(canvas, canvas_pixel_from_latlon, georef, size_px, source_gsd_m=source_gsd)
        logger.info(
            "stitched %dx%d tiles at zoom %d into %dx%d px at %.3f m/px",
            canvas.shape[1] // t,
            canvas.shape[0] // t,
            zoom,
            *size_px,
            georef.gsd_m,
        )
        return Mosaic(image, georef, attribution=self.source.attribution or None)


def bbox_bounds_enu_m(bbox: BoundingBox, origin: GeoReference) -> tuple[float, float, float, float]:
    """The largest north-up ENU rectangle inside a lat/lon box: (east_min, north_min, east_max, north_max).

    A meridian or parallel is not quite a straight ENU line, so each edge is sampled.
    """
    probe = MosaicGeoref(gsd_m=1.0, top_left_east_m=0.0, top_left_north_m=0.0, origin=origin)
    s = np.linspace(0.0, 1.0, 17)
    lat_span = bbox.south_deg + s * (bbox.north_deg - bbox.south_deg)
    lon_span = bbox.west_deg + s * (bbox.east_deg - bbox.west_deg)
    west_e, _ = probe.enu_from_latlon(lat_span, np.full_like(s, bbox.west_deg))
    east_e, _ = probe.enu_from_latlon(lat_span, np.full_like(s, bbox.east_deg))
    _, south_n = probe.enu_from_latlon(np.full_like(s, bbox.south_deg), lon_span)
    _, north_n = probe.enu_from_latlon(np.full_like(s, bbox.north_deg), lon_span)
    return (float(west_e.max()), float(south_n.max()), float(east_e.min()), float(north_n.min()))


def fetch_xyz_mosaic(
    source: TileSource,
    bbox: BoundingBox,
    zoom: int,
    *,
    gsd_m: float | None = None,
    settings: FetchSettings | None = None,
    origin: GeoReference | None = None,
) -> Mosaic:
    """One call: fetch, stitch and georeference the tiles covering ``bbox`` (see :class:`TileFetcher`)."""
    return TileFetcher(source, settings).mosaic(bbox, zoom, gsd_m=gsd_m, origin=origin)


__all__ = [
    "BoundingBox",
    "FetchSettings",
    "FetchStats",
    "TileFetcher",
    "TileSource",
    "bbox_bounds_enu_m",
    "fetch_xyz_mosaic",
    "latlon_from_mercator_pixel",
    "mercator_pixel_from_latlon",
    "native_gsd_m",
    "tile_range",
]
