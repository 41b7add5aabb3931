"""The XYZ tile fetcher against a tile server on 127.0.0.1 started by the test.

The server generates 256 px PNG tiles; one tile carries a marker at a known latitude/longitude;
some paths misbehave: ``/flaky`` answers 500 once per tile then succeeds, ``/missing`` is 404,
``/slow`` sleeps before answering, ``/hang`` sleeps past the client timeout on the first try.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import cv2
import numpy as np
import pytest
from world_helpers import draw_marker, marker_centroid

from uasnav.errors import ConfigError, WorldError
from uasnav.world.xyz_tiles import (
    BoundingBox,
    FetchSettings,
    TileFetcher,
    TileSource,
    latlon_from_mercator_pixel,
    mercator_pixel_from_latlon,
    native_gsd_m,
    tile_range,
)

ZOOM = 17
TILE = 256
# The marker sits on the centre of a global pixel near Columbus, OH.
MARKER_LAT, MARKER_LON = 40.0004, -83.0198
_mx, _my = mercator_pixel_from_latlon(MARKER_LAT, MARKER_LON, ZOOM)
MARKER_PX = (int(_mx), int(_my))
MARKER_LAT, MARKER_LON = (
    float(v) for v in latlon_from_mercator_pixel(MARKER_PX[0] + 0.5, MARKER_PX[1] + 0.5, ZOOM)
)
BBOX = BoundingBox(south_deg=39.9990, west_deg=-83.0215, north_deg=40.0010, east_deg=-83.0185)


def _tile_png(z: int, x: int, y: int) -> bytes:
    # A smooth, tile-specific texture (values < 100) so the marker pad (100) and marker (255) stand out.
    rng = np.random.default_rng(z * 1_000_003 + x * 7919 + y)
    coarse = rng.integers(20, 90, size=(32, 32, 3), dtype=np.uint8)
    tile = np.ascontiguousarray(cv2.resize(coarse, (TILE, TILE), interpolation=cv2.INTER_LINEAR))
    if z == ZOOM and (x, y) == (MARKER_PX[0] // TILE, MARKER_PX[1] // TILE):
        draw_marker(tile, MARKER_PX[0] % TILE, MARKER_PX[1] % TILE)
    ok, data = cv2.imencode(".png", tile)
    assert ok
    return data.tobytes()


class _TileServer:
    def __init__(self) -> None:
        self.requests: collections.Counter[str] = collections.Counter()
        self.arrivals_s: list[float] = []
        self.lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: object) -> None:  # quiet
                pass

            def do_GET(self) -> None:
                with server.lock:
                    server.requests[self.path] += 1
                    count = server.requests[self.path]
                    server.arrivals_s.append(time.monotonic())
                parts = self.path.split("?")[0].strip("/").split("/")
                kind, (z, x, y) = parts[0], (int(parts[1]), int(parts[2]), int(parts[3].split(".")[0]))
                if kind == "missing":
                    self.send_error(404, "no such tile")
                    return
                if kind == "flaky" and count == 1:
                    self.send_error(500, "try again")
                    return
                if kind == "slow":
                    time.sleep(0.3)
                if kind == "hang" and count == 1:
                    time.sleep(1.5)
                body = _tile_png(z, x, y)
                try:
                    self.send_response(200)
                    self.send_header("Content-Type", "image/png")
                    self.send_header("Content-Length", str(len(body)))
                    self.end_headers()
                    self.wfile.write(body)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client gave up on a hung request

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(
            target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        )

    def url(self, kind: str) -> str:
        return f"http://127.0.0.1:{self.port}/{kind}/{{z}}/{{x}}/{{y}}.png"

    def total(self, prefix: str) -> int:
        return sum(n for path, n in self.requests.items() if path.startswith(prefix))


@pytest.fixture
def server() -> Iterator[_TileServer]:
    s = _TileServer()
    s.thread.start()
    try:
        yield s
    finally:
        s.httpd.shutdown()
        s.httpd.server_close()
        s.thread.join(timeout=5.0)


def _fast(**changes: object) -> FetchSettings:
    base = {
        "backoff_initial_s": 0.01,
        "backoff_max_s": 0.05,
        "timeout_s": 2.0,
        "rate_limit_per_s": 500.0,
        "deadline_s": 30.0,
    }
    base.update(changes)
    return FetchSettings.model_validate(base)


def test_web_mercator_math() -> None:
    x, y = mercator_pixel_from_latlon(0.0, 0.0, 0)
    assert (float(x), float(y)) == pytest.approx((128.0, 128.0))
    lat, lon = latlon_from_mercator_pixel(*mercator_pixel_from_latlon(40.0, -83.02, 17), 17)
    assert (float(lat), float(lon)) == pytest.approx((40.0, -83.02), abs=1e-10)
    assert native_gsd_m(0.0, 0) == pytest.approx(156543.034, rel=1e-6)


def test_marker_lands_at_its_lat_lon_and_cache_prevents_requests(server: _TileServer, tmp_path: Path) -> None:
    source = TileSource(url_template=server.url("ok"), attribution="Test tiles (CC0)")
    x0, y0, x1, y1 = tile_range(BBOX, ZOOM)
    n_tiles = (x1 - x0 + 1) * (y1 - y0 + 1)
    assert n_tiles >= 4  # the box spans tile borders
    fetcher = TileFetcher(source, _fast(cache_dir=tmp_path / "cache"))
    mosaic = fetcher.mosaic(BBOX, ZOOM)
    assert mosaic.attribution == "Test tiles (CC0)"
    assert mosaic.georef.is_north_up
    assert mosaic.gsd_m == pytest.approx(native_gsd_m(40.0, ZOOM), rel=1e-4)
    assert (
        float(mosaic.georef.origin.latitude_deg),
        float(mosaic.georef.origin.longitude_deg),
    ) == BBOX.center_deg
    # The box's ENU extent: 0.002 deg of latitude x 0.003 deg of longitude at 40 N.
    width_m, height_m = mosaic.size_m
    assert width_m == pytest.approx(0.003 * 111_320 * math.cos(math.radians(40.0)), rel=5e-3)
    assert height_m == pytest.approx(0.002 * 111_034, rel=5e-3)
    expected_col, expected_row = mosaic.pixel_from_latlon(MARKER_LAT, MARKER_LON)
    found_col, found_row = marker_centroid(mosaic.image_rgb)
    assert math.hypot(found_col - float(expected_col), found_row - float(expected_row)) < 0.5
    assert fetcher.stats.requests == n_tiles and fetcher.stats.cache_hits == 0
    assert server.total("/ok/") == n_tiles

    # Same box again with a fresh fetcher on the same cache: no request reaches the server.
    again = TileFetcher(source, _fast(cache_dir=tmp_path / "cache"))
    mosaic2 = again.mosaic(BBOX, ZOOM)
    assert again.stats.requests == 0 and again.stats.cache_hits == n_tiles
    assert server.total("/ok/") == n_tiles
    assert np.array_equal(mosaic.image_rgb, mosaic2.image_rgb)


def test_coarser_gsd_is_resampled(server: _TileServer) -> None:
    mosaic = TileFetcher(TileSource(url_template=server.url("ok")), _fast()).mosaic(BBOX, ZOOM, gsd_m=2.5)
    assert mosaic.gsd_m == 2.5
    expected = mosaic.pixel_from_latlon(MARKER_LAT, MARKER_LON)
    # The 3x3 px marker is area-averaged into about one pixel at 2.5 m/px: the brightest pixel is there.
    gray = mosaic.image_rgb.mean(axis=2)
    row, col = np.unravel_index(np.argmax(gray), gray.shape)
    assert math.hypot(col - float(expected[0]), row - float(expected[1])) < 1.0


def test_500_is_retried_with_backoff(server: _TileServer) -> None:
    fetcher = TileFetcher(TileSource(url_template=server.url("flaky")), _fast())
    fetcher.stitch(BBOX, ZOOM)
    x0, y0, x1, y1 = tile_range(BBOX, ZOOM)
    n_tiles = (x1 - x0 + 1) * (y1 - y0 + 1)
    assert fetcher.stats.retries == n_tiles  # every tile failed once
    assert fetcher.stats.requests == 2 * n_tiles
    assert all(count == 2 for count in server.requests.values())


def test_500_forever_gives_up_with_the_url(server: _TileServer) -> None:
    # max_retries=0: the first 500 is final.
    fetcher = TileFetcher(TileSource(url_template=server.url("flaky")), _fast(max_retries=0))
    with pytest.raises(
        WorldError,
        match=r"tile http://127\.0\.0\.1:\d+/flaky/17/\d+/\d+\.png failed after 1 attempts: HTTP 500",
    ):
        fetcher.tile_bytes(ZOOM, 1, 2)


def test_404_is_a_clear_error_naming_url_and_status(server: _TileServer) -> None:
    source = TileSource(url_template=server.url("missing") + "?key={apikey}", api_key="s3cret-key")
    fetcher = TileFetcher(source, _fast())
    with pytest.raises(WorldError, match=r"/missing/17/\d+/\d+\.png\?key=\*\*\* -> HTTP 404") as info:
        fetcher.stitch(BBOX, ZOOM)
    assert "s3cret" not in str(info.value)
    assert fetcher.stats.retries == 0  # a 4xx is not retried


def test_slow_tile_is_waited_for(server: _TileServer) -> None:
    fetcher = TileFetcher(TileSource(url_template=server.url("slow")), _fast(max_workers=4))
    canvas, _ = fetcher.stitch(BBOX, ZOOM)
    assert fetcher.stats.retries == 0
    assert canvas.shape[0] % TILE == 0 and canvas.max() == 255


def test_timeout_is_retried(server: _TileServer) -> None:
    # The first request hangs for 1.5 s, past the 0.5 s timeout; the retry is answered at once.
    fetcher = TileFetcher(TileSource(url_template=server.url("hang")), _fast(timeout_s=0.5))
    data = fetcher.tile_bytes(ZOOM, 5, 6)
    assert data.startswith(b"\x89PNG")
    assert fetcher.stats.retries >= 1
    assert server.requests["/hang/17/5/6.png"] == fetcher.stats.retries + 1


def test_rate_limit_spaces_requests(server: _TileServer) -> None:
    fetcher = TileFetcher(
        TileSource(url_template=server.url("ok")), _fast(rate_limit_per_s=10.0, max_workers=4)
    )
    fetcher.stitch(BBOX, ZOOM)
    arrivals = sorted(server.arrivals_s)
    assert len(arrivals) >= 4
    # n request starts >= 0.1 s apart span at least (n - 1) * 0.1 s; 0.1 s of slack for a loaded
    # machine delaying the first arrival. Unlimited, the 4 workers would finish in ~10 ms.
    assert arrivals[-1] - arrivals[0] >= (len(arrivals) - 1) * 0.1 - 0.1


def test_subdomains_and_key_param() -> None:
    source = TileSource(
        url_template="https://{s}.tiles.example/{z}/{x}/{y}.jpg?style=sat",
        api_key="k&1",
        api_key_param="token",
    )
    assert source.url(3, 1, 2) == "https://a.tiles.example/3/1/2.jpg?style=sat&token=k%261"
    assert source.url(3, 1, 3).startswith("https://b.tiles.example/3/1/3.jpg")  # round-robin on x + y
    assert "k%261" not in source.redact(source.url(3, 1, 2))


@pytest.mark.parametrize(
    ("template", "message"),
    [
        ("https://tiles.example/{z}/{x}.png", r"lacks \{y\}"),
        ("https://tiles.example/{z}/{x}/{y}/{layer}.png", r"unknown placeholders \['layer'\]"),
        ("https://tiles.example/{z}/{x}/{y}.png?k={apikey}", r"no api_key"),
    ],
)
def test_bad_templates(template: str, message: str) -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match=message):
        TileSource(url_template=template)


def test_bbox_parse_and_limits(server: _TileServer) -> None:
    assert BoundingBox.parse("39.999, -83.0215, 40.001, -83.0185").north_deg == 40.001
    with pytest.raises(ConfigError, match="four numbers"):
        BoundingBox.parse("1,2,3")
    with pytest.raises(ConfigError, match="south < north"):
        BoundingBox.parse("40.1,-83,40.0,-82.9")
    fetcher = TileFetcher(TileSource(url_template=server.url("ok")), _fast(max_tiles=2))
    with pytest.raises(ConfigError, match="max_tiles=2"):
        fetcher.stitch(BBOX, ZOOM)
    assert server.total("/") == 0


def test_world_from_tiles_one_resampling_and_cache(server: _TileServer, tmp_path: Path) -> None:
    from uasnav.config import validate_mapping
    from uasnav.world.builder import build_world
    from uasnav.world.folder import load_world
    from uasnav.world.spec import WorldSpec

    data = {
        "name": "tiles",
        "source": {
            "kind": "tiles",
            "tiles": {"url_template": server.url("ok"), "attribution": "Test tiles (CC0)"},
            "bbox": BBOX.model_dump(),
            "zoom": ZOOM,
            "fetch": {"cache_dir": str(tmp_path / "cache")},
        },
        "margin_m": 20.0,
        "grid": {"rows": 3, "cols": 3, "spacing_east_m": 40.0, "spacing_north_m": 30.0},
        "tiles": {
            "raw_size_px": [64, 36],
            "raw_footprint_m": [32.0, 18.0],
            "match_size_px": [48, 36],
            "match_footprint_m": [24.0, 18.0],
        },
    }
    spec = validate_mapping(WorldSpec, data, source="test")
    world = load_world(build_world(spec, tmp_path / "w"))
    assert world.manifest.source_kind == "tiles" and world.manifest.attribution == "Test tiles (CC0)"
    mosaic = world.mosaic()
    assert mosaic.gsd_m == pytest.approx(native_gsd_m(40.0, ZOOM), rel=1e-6)
    assert (world.georef.latitude_deg, world.georef.longitude_deg) == pytest.approx(BBOX.center_deg)
    expected = mosaic.pixel_from_latlon(MARKER_LAT, MARKER_LON)
    found = marker_centroid(mosaic.image_rgb)
    assert math.hypot(found[0] - float(expected[0]), found[1] - float(expected[1])) < 0.5
    assert float(mosaic.image_rgb.max()) >= 250  # resampled once: the 3 px marker keeps its peak
    first = server.total("/ok/")
    build_world(spec, tmp_path / "w")  # rebuild: every tile from the cache
    assert server.total("/ok/") == first


def test_cli_build_from_tiles_keeps_the_key_secret(
    server: _TileServer, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from uasnav.cli import main

    monkeypatch.setenv("UASNAV_TILES_API_KEY", "t0p-s3cret")
    bbox = f"{BBOX.south_deg},{BBOX.west_deg},{BBOX.north_deg},{BBOX.east_deg}"
    out = tmp_path / "w"
    args = ["world", "build", "--tiles", server.url("ok"), "--bbox", bbox, "--zoom", str(ZOOM)]
    args += ["--attribution", "Test tiles", "--tile-cache", str(tmp_path / "cache"), "--out", str(out)]
    args += ["--set", "grid.rows=3", "--set", "grid.cols=3", "--set", "margin_m=20"]
    args += ["--set", "max_tile_upsampling=8"]  # z17 is 0.9 m/px: coarse for 0.15 m/px tiles
    assert main(args) == 0, capsys.readouterr().err
    manifest = (out / "world.json").read_text()
    assert "t0p-s3cret" not in manifest and '"api_key": "***"' in manifest
    assert all("key=t0p-s3cret" in path for path in server.requests)  # the key did reach the service
    assert not any("s3cret" in str(p) for p in (tmp_path / "cache").rglob("*"))
