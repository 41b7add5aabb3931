"""Worlds: satellite mosaics with georeference, XYZ tiles, the procedural residential block,
landmark grids and world folders.

The public names below are imported lazily (on first attribute access) so that
``import uasnav.world`` and the CLI stay cheap; ``from uasnav.world import load_world`` works as usual.
"""

from __future__ import annotations

from uasnav._lazy import lazy_exports

_EXPORTS: dict[str, str] = {
    "World": "uasnav.world.folder",
    "load_world": "uasnav.world.folder",
    "build_world": "uasnav.world.builder",
    "WorldSpec": "uasnav.world.spec",
    "GridSpec": "uasnav.world.spec",
    "TileGeometry": "uasnav.world.spec",
    "load_preset": "uasnav.world.spec",
    "load_spec_file": "uasnav.world.spec",
    "preset_names": "uasnav.world.spec",
    "Mosaic": "uasnav.world.mosaic",
    "MosaicGeoref": "uasnav.world.georef",
    "LOCAL_ENU_CRS": "uasnav.world.georef",
    "load_mosaic": "uasnav.world.mosaic_io",
    "save_mosaic": "uasnav.world.mosaic_io",
    "MosaicSidecar": "uasnav.world.mosaic_io",
    "TileSource": "uasnav.world.xyz_tiles",
    "BoundingBox": "uasnav.world.xyz_tiles",
    "FetchSettings": "uasnav.world.xyz_tiles",
    "fetch_xyz_mosaic": "uasnav.world.xyz_tiles",
    "Landmark": "uasnav.world.grid",
    "LandmarkGrid": "uasnav.world.grid",
    "Direction": "uasnav.world.grid",
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
