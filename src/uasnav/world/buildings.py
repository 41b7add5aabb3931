"""Building footprints with heights for imagery worlds: GeoJSON in, extruded meshes out (issue 14).

An imagery world (GeoTIFF, image + sidecar, XYZ tiles) is flat. Put building footprints next to
it as ``<world>/buildings.geojson`` (:func:`add_buildings` validates and copies a file there) and
the simulator's 3D scene extrudes them: walls from the footprint to ``height``, a flat roof
textured with the imagery seen from above (``uasnav.world.procedural.meshes`` does the same for
the procedural block). Without the file the world stays flat.

The file is an RFC 7946 FeatureCollection (WGS84 longitude/latitude, as OpenStreetMap exports
give) of Polygon or MultiPolygon features. Heights, in this order: a numeric ``height``
property in metres (``"12"``, ``"12 m"`` and ``"12.5m"`` are read too), else
``building:levels`` x 3 m, else the ``default_height_m`` of :func:`load_buildings` (6 m) —
such features are counted in the log. Inner rings (courtyards) are not cut out.
"""

from __future__ import annotations

import json
import logging
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import WorldError
from uasnav.frames import GeoReference

logger = logging.getLogger(__name__)

BUILDINGS_FILE = "buildings.geojson"
LEVEL_HEIGHT_M = 3.0
_NUMBER = re.compile(r"^\s*([0-9]+(?:\.[0-9]+)?)\s*(m|metres|meters)?\s*$")


@dataclass(frozen=True)
class Footprint:
    """A building: its outer ring in ENU metres ``[N, 2]`` (counter-clockwise, not closed) and height."""

    polygon_enu_m: NDArray[np.float64]
    height_m: float


def _height(properties: dict[str, Any], default_height_m: float) -> tuple[float, bool]:
    value = properties.get("height")
    if value is not None:
        if isinstance(value, int | float) and math.isfinite(value) and value > 0:
            return float(value), True
        match = _NUMBER.match(str(value))
        if match:
            return float(match.group(1)), True
    levels = properties.get("building:levels")
    try:
        if levels is not None and float(levels) > 0:
            return float(levels) * LEVEL_HEIGHT_M, True
    except (TypeError, ValueError):
        pass
    return default_height_m, False


def _signed_area(ring: NDArray[np.float64]) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def load_buildings(
    path: str | Path, origin: GeoReference, *, default_height_m: float = 6.0
) -> list[Footprint]:
    """Footprints of a GeoJSON file in the ENU frame of ``origin``; a :class:`WorldError` names what is wrong."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise WorldError(f"{path}: cannot read building footprints ({error})") from None
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise WorldError(
            f"{path}: expected a GeoJSON FeatureCollection, got {str(data.get('type') if isinstance(data, dict) else type(data).__name__)!r}"
        )
    footprints: list[Footprint] = []
    defaulted = 0
    for index, feature in enumerate(data.get("features", [])):
        geometry = (feature or {}).get("geometry") or {}
        kind = geometry.get("type")
        if kind == "Polygon":
            polygons = [geometry.get("coordinates", [])]
        elif kind == "MultiPolygon":
            polygons = list(geometry.get("coordinates", []))
        else:
            raise WorldError(
                f"{path}: feature {index} is a {kind!r}; building footprints must be Polygon or MultiPolygon"
            )
        height, known = _height(feature.get("properties") or {}, default_height_m)
        defaulted += not known
        if not (0.5 <= height <= 1000.0):
            raise WorldError(f"{path}: feature {index} has height {height!r} m; expected 0.5-1000 m")
        for rings in polygons:
            try:
                outer = np.asarray(rings[0], dtype=np.float64)[:, :2]
            except (IndexError, ValueError, TypeError):
                raise WorldError(
                    f"{path}: feature {index} has malformed coordinates (expected [[lon, lat], ...])"
                ) from None
            if np.allclose(outer[0], outer[-1]):
                outer = outer[:-1]
            if len(outer) < 3:
                raise WorldError(
                    f"{path}: feature {index} has a ring of {len(outer)} points; a footprint needs 3 or more"
                )
            lon, lat = outer[:, 0], outer[:, 1]
            if np.any(np.abs(lat) > 90) or np.any(np.abs(lon) > 180):
                raise WorldError(
                    f"{path}: feature {index} has coordinates outside lon/lat ranges (GeoJSON is WGS84 lon, lat)"
                )
            enu = origin.enu_from_geodetic(lat, lon, 0.0)[:, :2]
            if _signed_area(enu) < 0:
                enu = enu[::-1]
            footprints.append(Footprint(np.ascontiguousarray(enu), height))
    if defaulted:
        logger.info(
            "%s: %d buildings without height or building:levels got %.1f m", path, defaulted, default_height_m
        )
    return footprints


def add_buildings(world_root: str | Path, geojson_path: str | Path) -> Path:
    """Validate a GeoJSON of footprints against a world and copy it in as ``buildings.geojson``."""
    from uasnav.world.folder import load_world

    world = load_world(world_root)
    footprints = load_buildings(geojson_path, world.georef)
    if not footprints:
        raise WorldError(f"{geojson_path}: no building footprints found")
    target = Path(world_root) / BUILDINGS_FILE
    shutil.copyfile(geojson_path, target)
    logger.info("added %d building footprints to %s", len(footprints), world_root)
    return target


def triangulate_polygon(points: NDArray[np.float64]) -> NDArray[np.int64]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon ``[N, 2]``: int [N - 2, 3]."""
    n = len(points)
    remaining = list(range(n))
    triangles: list[list[int]] = []

    def cross(o: int, a: int, b: int) -> float:
        return float(
            (points[a, 0] - points[o, 0]) * (points[b, 1] - points[o, 1])
            - (points[a, 1] - points[o, 1]) * (points[b, 0] - points[o, 0])
        )

    def inside(p: int, a: int, b: int, c: int) -> bool:
        return cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0

    guard = 0
    while len(remaining) > 3 and guard < 10 * n * n:
        guard += 1
        m = len(remaining)
        for k in range(m):
            a, b, c = remaining[(k - 1) % m], remaining[k], remaining[(k + 1) % m]
            if cross(a, b, c) <= 1e-12:
                continue  # reflex or degenerate corner
            if any(inside(p, a, b, c) for p in remaining if p not in (a, b, c)):
                continue
            triangles.append([a, b, c])
            remaining.pop(k)
            break
        else:
            # No ear (a self-touching ring): fall back to a fan so that the roof is still closed.
            break
    for k in range(1, len(remaining) - 1):
        triangles.append([remaining[0], remaining[k], remaining[k + 1]])
    return np.asarray(triangles, dtype=np.int64).reshape(-1, 3)


def building_meshes(
    footprints: list[Footprint],
    image_rgb: NDArray[np.uint8],
    gsd_m: float,
    top_left_enu_m: tuple[float, float],
    options: Any = None,
    *,
    latitude_deg: float = 40.0,
) -> Any:
    """``SceneMeshes`` of extruded footprints: walls lit by the reference sun, roofs from the imagery."""
    from uasnav.perturbation import REFERENCE
    from uasnav.world.procedural.meshes import MeshOptions, build_footprint_meshes
    from uasnav.world.sun import sun_position

    options = options if options is not None else MeshOptions()
    east0, north0 = top_left_enu_m
    solids = []
    for footprint in footprints:
        ring = footprint.polygon_enu_m
        # Layout metres of the mosaic (x east, y south from its top-left corner): clockwise there.
        layout_ring = np.stack([ring[:, 0] - east0, north0 - ring[:, 1]], axis=1)
        solids.append((layout_ring, triangulate_polygon(ring), footprint.height_m))
    sun = sun_position(REFERENCE.ground.sun, latitude_deg=latitude_deg, longitude_deg=0.0)
    return build_footprint_meshes(solids, image_rgb, gsd_m, top_left_enu_m, sun, REFERENCE.ground, options)


__all__ = [
    "BUILDINGS_FILE",
    "Footprint",
    "add_buildings",
    "building_meshes",
    "load_buildings",
    "triangulate_polygon",
]
