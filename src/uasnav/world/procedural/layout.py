"""The layout: typed objects of a residential block and their rasters; generation; save/load.

A :class:`Layout` is generated once per seed. It holds the object lists (streets, lots,
buildings, trees, cars, ...) and the rasters every appearance is rendered from:

========================  =====================  ==============================================
name                      array                  meaning
========================  =====================  ==============================================
``material``              uint8 [H, W]           surface material id (:class:`Material`), no trees
``canopy``                uint8 [H, W]           tree-canopy material id, 0 where no crown
``surface_height_cm``     uint16 [H, W]          roofs, cars, hedges, fences above ground (cm)
``canopy_height_cm``      uint16 [H, W]          height of the crown surface, 0 where none (cm)
``surface_normal_xy``     int8 [H, W, 2]         surface normal (x east, y south) * 127
``canopy_normal_xy``      int8 [H, W, 2]         crown normal (x east, y south) * 127
``ground_detail``         int8 [H, W]            texture (grass, asphalt grain, mowing stripes)
``canopy_detail``         int8 [H, W]            crown texture (clumps and gaps)
========================  =====================  ==============================================

``semantic`` (uint8 [H, W], :class:`SemanticClass`), ``height_m``, ``surface_height_m`` and
``canopy_height_m`` (float32 [H, W], metres) are derived. Heights are kept in whole centimetres
(half the memory of float32, and exact in files). The grid's top-left is the north-west corner, north up; pixel ``(col, row)`` is
centred at ``((col + 0.5) * gsd_m, (row + 0.5) * gsd_m)`` layout metres (east, south).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import zipfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from uasnav.errors import WorldError
from uasnav.perturbation import ChangeSpec
from uasnav.world.procedural.cars import (
    driveway_slots,
    make_car,
    map_car_spots_m,
    map_park_offset_m,
    rasterize_cars,
    repark_offset_m,
    street_slots,
)
from uasnav.world.procedural.classes import SEMANTIC_OF_MATERIAL, Material, SemanticClass, lawn_material
from uasnav.world.procedural.clutter import draw_clutter, rasterize_clutter
from uasnav.world.procedural.courts import place_court, rasterize_courts
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL
from uasnav.world.procedural.geometry import (
    draw_polyline,
    fill_circle,
    fill_polygon,
    rect_corners,
    to_px_fixed,
)
from uasnav.world.procedural.houses import generate_house, rasterize_buildings
from uasnav.world.procedural.lots import (
    HousePlan,
    _occupancy,
    generate_lots,
    lot_frame,
    lot_size_m,
    yard_objects,
)
from uasnav.world.procedural.noise import value_noise
from uasnav.world.procedural.objects import (
    Building,
    Car,
    Fence,
    Hedge,
    LayoutObjects,
    Lot,
    ParkingSlot,
    Paved,
    Pool,
    Tree,
)
from uasnav.world.procedural.roads import draw_streets, generate_streets, street_patch_corners
from uasnav.world.procedural.spec import LayoutSpec
from uasnav.world.procedural.vegetation import (
    canopy_normals,
    make_tree,
    park_trees,
    rasterize_trees,
    street_trees,
)

LOGGER = logging.getLogger(__name__)
#: 2: garden clutter and sports courts; cars parked along their slots.
LAYOUT_FORMAT_VERSION = 2
#: The map's day (``clutter.draw_clutter``); a flight change of seed ``k`` is day ``CHANGE_DAY + k``.
MAP_DAY = 0
CHANGE_DAY = 1000
_COURT_FRACTION = 0.35  # of the empty lots: a tennis or basketball court
_RASTERS = (
    "material",
    "canopy",
    "surface_height_cm",
    "canopy_height_cm",
    "surface_normal_xy",
    "canopy_normal_xy",
    "ground_detail",
    "canopy_detail",
)


def _to_cm(height_m: np.ndarray) -> np.ndarray:
    return np.round(height_m * np.float32(100.0)).astype(np.uint16)


def _from_cm(height_cm: np.ndarray) -> np.ndarray:
    out = height_cm.astype(np.float32)
    out /= np.float32(100.0)
    return out


def quantise_heights(height_m: np.ndarray) -> np.ndarray:
    """float32 heights rounded to whole centimetres, exactly as a save/load round trip gives."""
    return _from_cm(_to_cm(height_m))


@dataclasses.dataclass(eq=False)
class Layout:
    """A generated block: spec, objects and rasters (see the module docstring for shapes)."""

    spec: LayoutSpec
    objects: LayoutObjects
    material: np.ndarray
    canopy: np.ndarray
    surface_height_cm: np.ndarray
    canopy_height_cm: np.ndarray
    surface_normal_xy: np.ndarray
    canopy_normal_xy: np.ndarray
    ground_detail: np.ndarray
    canopy_detail: np.ndarray
    #: years after the map this layout stands (``epochs.epoch_layout``): the age of road paint.
    epoch_years: int = 0
    _cache: dict[str, Any] = dataclasses.field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.material.shape[0]), int(self.material.shape[1]))

    @property
    def gsd_m(self) -> float:
        return self.spec.gsd_m

    @property
    def semantic(self) -> np.ndarray:
        """uint8 [H, W] :class:`SemanticClass` per pixel (tree crowns over what is below)."""
        if "semantic" not in self._cache:
            sem = SEMANTIC_OF_MATERIAL[self.material]
            sem[self.canopy > 0] = SemanticClass.TREE
            self._cache["semantic"] = sem
        return self._cache["semantic"]  # type: ignore[no-any-return]

    @property
    def height_m(self) -> np.ndarray:
        """float32 [H, W] height of the top surface above ground (roofs, crowns, cars), m."""
        return _from_cm(np.maximum(self.surface_height_cm, self.canopy_height_cm))

    @property
    def surface_height_m(self) -> np.ndarray:
        """float32 [H, W] height of roofs, cars, hedges and fences above ground, m."""
        return _from_cm(self.surface_height_cm)

    @property
    def canopy_height_m(self) -> np.ndarray:
        """float32 [H, W] height of the crown surface (0 where no crown), m."""
        return _from_cm(self.canopy_height_cm)

    @property
    def houses(self) -> tuple[Building, ...]:
        return self.objects.houses

    @property
    def trees(self) -> tuple[Tree, ...]:
        return self.objects.trees

    @property
    def cars(self) -> tuple[Car, ...]:
        return self.objects.cars

    def same_rasters(self, other: Layout) -> bool:
        """True when every raster is identical (array equality)."""
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in _RASTERS)

    # --- change over time ---------------------------------------------------------------------
    def changed(self, change: ChangeSpec) -> Layout:
        """This layout after ``change`` (seeded); cached, and ``self`` when nothing changes."""
        if change.moved_cars_fraction == 0.0 and change.changed_houses == 0 and change.tree_growth_m == 0.0:
            return self
        key = "changed:" + change.model_dump_json()
        cache = self._cache
        if key not in cache:
            for old in [k for k in cache if k.startswith("changed:")]:
                del cache[old]  # keep one changed epoch: memory, not speed, is the limit
            # Flights render the changed epoch from now on: drop this epoch's render caches.
            for old in [k for k in cache if k not in ("noise", "semantic")]:
                del cache[old]
            objects = apply_change(self.spec, self.objects, change)
            cache[key] = rasterize(self.spec, objects, noise=self._noise())
        return cache[key]  # type: ignore[no-any-return]

    def _noise(self) -> tuple[np.ndarray, np.ndarray]:
        if "noise" not in self._cache:
            self._cache["noise"] = make_noise(self.spec)
        return self._cache["noise"]  # type: ignore[no-any-return]

    # --- files ----------------------------------------------------------------------------------
    def save(self, directory: str | Path) -> Path:
        """Write ``layout.json`` (spec + objects) and ``layout.npz`` (rasters) into ``directory``."""
        path = Path(directory)
        path.mkdir(parents=True, exist_ok=True)
        meta = {
            "format_version": LAYOUT_FORMAT_VERSION,
            "spec": self.spec.model_dump(mode="json"),
            "objects": self.objects.to_json(),
            "semantic_classes": {c.name.lower(): int(c) for c in SemanticClass},
        }
        (path / "layout.json").write_text(json.dumps(meta), encoding="utf-8")
        # An .npz (readable by numpy.load) written with fast deflate.
        with zipfile.ZipFile(
            path / "layout.npz", "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1
        ) as archive:
            for name in _RASTERS:
                array = getattr(self, name)
                with archive.open(name + ".npy", "w", force_zip64=True) as handle:
                    np.lib.format.write_array(handle, np.ascontiguousarray(array), allow_pickle=False)
        return path

    @classmethod
    def load(cls, directory: str | Path) -> Layout:
        """Read a layout written by :meth:`save` (exact round trip)."""
        path = Path(directory)
        meta_path, npz_path = path / "layout.json", path / "layout.npz"
        for p in (meta_path, npz_path):
            if not p.is_file():
                raise WorldError(
                    f"layout file {str(p)!r} is missing; write it with Layout.save({str(path)!r})"
                )
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as error:
            raise WorldError(f"{meta_path}: not valid JSON ({error})") from None
        version = meta.get("format_version")
        if version != LAYOUT_FORMAT_VERSION:
            raise WorldError(
                f"{meta_path}: layout format_version {version!r} is not {LAYOUT_FORMAT_VERSION}; regenerate it"
            )
        spec = LayoutSpec(**meta["spec"])
        objects = LayoutObjects.from_json(meta["objects"])
        with np.load(npz_path) as data:
            missing = [n for n in _RASTERS if n not in data]
            if missing:
                raise WorldError(f"{npz_path}: rasters {missing} missing; regenerate the layout")
            rasters = {n: data[n] for n in _RASTERS}
        if rasters["material"].shape != spec.shape_px:
            raise WorldError(
                f"{npz_path}: raster shape {rasters['material'].shape} does not match spec {spec.shape_px}"
            )
        return cls(spec=spec, objects=objects, **rasters)


# --- generation ---------------------------------------------------------------------------------


def make_noise(spec: LayoutSpec) -> tuple[np.ndarray, np.ndarray]:
    """(ground detail int8 [H, W], crown clump int8 [H, W]) noise, deterministic in the seed.

    Ground detail: per-pixel grain plus octaves of 0.35, 1.5, 6 and 25 m; clumps: 0.8 m and
    0.3 m octaves; both about unit std, stored as int8 at 127 / 3 per std.
    """
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 1]))
    shape = spec.shape_px
    g = spec.gsd_m
    # Uniform bytes are the cheapest per-pixel grain (std of U(0, 255) is 73.6).
    acc = rng.integers(0, 256, shape, dtype=np.uint8).astype(np.float32)
    acc -= 127.5
    acc *= 0.55 / 73.6
    for scale_m, weight in ((0.35, 0.45), (1.5, 0.35), (6.0, 0.3), (25.0, 0.3)):
        octave = value_noise(shape, scale_m / g, rng)
        cv2.scaleAdd(octave, weight, acc, dst=acc)
        del octave
    norm = float(acc[::7, ::7].std()) or 1.0
    acc *= 127.0 / (3.0 * norm)
    np.clip(acc, -127.0, 127.0, out=acc)
    ground_i8 = acc.astype(np.int8)
    del acc
    clump = value_noise(shape, 0.8 / g, rng)
    fine = value_noise(shape, 0.3 / g, rng)
    cv2.scaleAdd(fine, 0.5, clump, dst=clump)
    del fine
    clump *= 127.0 / (3.0 * 1.12)
    np.clip(clump, -127.0, 127.0, out=clump)
    return ground_i8, clump.astype(np.int8)


def generate_layout(spec: LayoutSpec) -> Layout:
    """Generate the block of ``spec`` (deterministic in ``spec``): objects, then rasters."""
    seeds = np.random.SeedSequence([spec.seed, 0]).spawn(6)
    rng_streets, rng_lots, rng_houses, rng_trees, rng_cars, rng_misc = (
        np.random.default_rng(s) for s in seeds
    )
    streets = generate_streets(spec, rng_streets)
    lots = generate_lots(spec, streets, rng_lots)
    buildings: list[Building] = []
    paved: list[Paved] = []
    pools: list[Pool] = []
    fences: list[Fence] = []
    hedges: list[Hedge] = []
    trees: list[Tree] = []
    slots: list[ParkingSlot] = []
    aprons = []
    for lot in lots:
        plan: HousePlan | None = None
        if not lot.vacant:
            new, plan = generate_house(lot, len(buildings), rng_houses)
            buildings.extend(new)
        p, pl, f, h, shrubs = yard_objects(lot, plan, streets[lot.street], spec, rng_houses)
        paved.extend(p)
        pools.extend(pl)
        fences.extend(f)
        hedges.extend(h)
        hedges.extend(Hedge((c, c), round(r * 1.6, 3), round(2 * r, 3)) for c, r in shrubs)
        if plan is not None:
            lot_slots = driveway_slots(lot, plan)
            slots.extend(lot_slots)
            frame = lot_frame(lot)
            aprons.append(frame.world(0.5 * (plan.garage_u0 + plan.garage_u1), -2.5))
        trees.extend(_lot_trees(lot, plan, len(trees), rng_trees, spec))
    trees.extend(street_trees(streets, aprons, len(trees), rng_trees, (spec.width_m, spec.height_m)))
    # Woods and scattered trees on the land outside streets and lots.
    occ = _occupancy(spec, streets)
    for lot in lots:
        cv2.fillPoly(occ, [to_px_fixed(lot.polygon_m, 0.5)], 1, cv2.LINE_8, 3)
    free = (cv2.erode(1 - occ, np.ones((7, 7), np.uint8)) > 0).astype(np.uint8)
    trees.extend(park_trees(free, 0.5, spec.park_tree_density_per_ha, len(trees), rng_trees))
    slots.extend(street_slots(streets, aprons, rng_cars))
    cars: list[Car] = []
    for k, slot in enumerate(slots):
        p_fill = spec.street_parking_fraction if slot.lot < 0 else min(0.95, spec.cars_per_lot / 2.0)
        if rng_cars.random() < p_fill:
            cars.append(make_car(len(cars), slot, rng_cars, along_m=map_park_offset_m(spec.seed, k)))
    # Courts on some of the empty lots (their own stream: the rest of the block is drawn as before).
    rng_courts = np.random.default_rng(np.random.SeedSequence([spec.seed, 8]))
    courts = []
    for lot in lots:
        if lot.vacant and rng_courts.random() < _COURT_FRACTION:
            court = place_court(lot, rng_courts)
            if court is not None:
                courts.append(court)
    # Resurfaced patches on the carriageways.
    for street in streets:
        pts = np.asarray(street.points_m)
        for _ in range(int(rng_misc.poisson(len(pts) * 2.0 / 90.0))):
            corners = street_patch_corners(pts, rng_misc, (1.0, 4.0), (0.6, 1.8))
            paved.insert(
                0, Paved(tuple((float(x), float(y)) for x, y in corners), int(Material.ASPHALT_PATCH))
            )
    objects = LayoutObjects(
        streets=streets,
        lots=lots,
        buildings=tuple(buildings),
        paved=tuple(paved),
        pools=tuple(pools),
        fences=tuple(fences),
        hedges=tuple(hedges),
        trees=tuple(trees),
        cars=tuple(cars),
        parking_slots=tuple(slots),
        courts=tuple(courts),
    )
    objects = dataclasses.replace(
        objects, clutter=draw_clutter(spec.seed, objects, MAP_DAY, 0.0, DEFAULT_EPOCH_MODEL.day)
    )
    LOGGER.debug(
        "layout seed %d: %d lots, %d buildings, %d trees, %d cars",
        spec.seed,
        len(lots),
        len(buildings),
        len(trees),
        len(cars),
    )
    return rasterize(spec, objects)


def _lot_trees(
    lot: Lot, plan: HousePlan | None, first: int, rng: np.random.Generator, spec: LayoutSpec
) -> list[Tree]:
    frame = lot_frame(lot)
    width, depth = lot_size_m(lot)
    half_w = width / 2.0 - 1.5
    n = int(rng.poisson(spec.trees_per_lot * (1.6 if plan is None else 1.0)))
    trees: list[Tree] = []
    for _ in range(n):
        for _attempt in range(6):
            u = float(rng.uniform(-half_w, half_w))
            v = float(rng.uniform(2.0, depth - 1.5))
            if plan is not None:
                in_house = (
                    plan.u0 - 1.5 < u < plan.garage_u1 + 1.5 or plan.garage_u0 - 1.5 < u < plan.u1 + 1.5
                )
                if in_house and plan.garage_v_front - 2.5 < v < plan.v_back + 1.5:
                    continue
                on_drive = plan.garage_u0 - 1.0 < u < plan.garage_u1 + 1.0 and v < plan.garage_v_front
                if on_drive:
                    continue
            trees.append(make_tree(first + len(trees), frame.world(u, v), rng))
            break
    return trees


def rasterize(
    spec: LayoutSpec,
    objects: LayoutObjects,
    *,
    noise: tuple[np.ndarray, np.ndarray] | None = None,
    mowing_seed: int | None = None,
) -> Layout:
    """Draw ``objects`` into the layout rasters (bottom layer first).

    ``mowing_seed`` (default: the layout seed) lays out the mowing stripes of the lawns: another
    year's lawns were mown another way (``epochs``).
    """
    shape = spec.shape_px
    g = spec.gsd_m
    ground_noise, clump = noise if noise is not None else make_noise(spec)
    material = np.full(shape, Material.GRASS, dtype=np.uint8)
    # Unmown patches in open land follow the coarse texture.
    # (decided on a 1/16 grid and smoothly upsampled: cheap, and the patches get soft outlines)
    small = cv2.resize(
        ground_noise.astype(np.float32),
        (shape[1] // 16 + 1, shape[0] // 16 + 1),
        interpolation=cv2.INTER_AREA,
    )
    small = cv2.GaussianBlur(small, (0, 0), 2.0)
    rough = cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR) < -6.0
    material[rough] = Material.GRASS_ROUGH
    for lot in objects.lots:
        fill_polygon(
            material,
            lot.polygon_m,
            g,
            int(Material.GRASS_ROUGH if lot.vacant else lawn_material(lot.lawn_variant)),
        )
    draw_streets(material, objects.streets, g)
    # Resurfaced patches only ever cover carriageway.
    patches = np.zeros(shape, dtype=np.uint8)
    for item in objects.paved:
        if item.material == Material.ASPHALT_PATCH:
            fill_polygon(patches, item.polygon_m, g, 1)
    patched = patches > 0
    material[patched & (material == Material.ASPHALT)] = Material.ASPHALT_PATCH
    material[patched & (material == Material.ASPHALT_MINOR)] = Material.ASPHALT_PATCH_MINOR
    del patched
    del patches
    for item in objects.paved:
        if item.material != Material.ASPHALT_PATCH:
            fill_polygon(material, item.polygon_m, g, item.material)
    rasterize_courts(objects.courts, material, g)
    for site in objects.construction_sites:
        fill_polygon(material, site, g, int(Material.BARE_SOIL))
    surface_h = np.zeros(shape, dtype=np.float32)
    surface_n = np.zeros((*shape, 2), dtype=np.int8)
    for pool in objects.pools:
        _draw_pool(material, pool, g)
    for fence in objects.fences:
        draw_polyline(material, fence.points_m, g, fence.material, fence.width_m)
        draw_polyline(surface_h, fence.points_m, g, fence.height_m, fence.width_m)
    for hedge in objects.hedges:
        mat = Material.HEDGE
        if hedge.points_m[0] == hedge.points_m[-1]:
            mat = Material.SHRUB_DECIDUOUS if deciduous_shrub(hedge.points_m[0]) else Material.SHRUB
        draw_polyline(material, hedge.points_m, g, int(mat), hedge.width_m)
        draw_polyline(surface_h, hedge.points_m, g, hedge.height_m, hedge.width_m)
    # Ground texture: shared noise, shingle courses on roofs, mowing stripes on kept lawns.
    detail = ground_noise.copy()
    rasterize_buildings(objects.buildings, material, surface_h, surface_n, detail, g, spec.seed)
    rasterize_cars(objects.cars, material, surface_h, surface_n, g)
    rasterize_clutter(objects.clutter, material, surface_h, surface_n, g)
    for lot in objects.lots:
        if not lot.vacant:
            _mowing_stripes(detail, material, lot, g, spec.seed if mowing_seed is None else mowing_seed)
    canopy = np.zeros(shape, dtype=np.uint8)
    canopy_h = np.zeros(shape, dtype=np.float32)
    canopy_detail = np.zeros(shape, dtype=np.int8)
    rasterize_trees(objects.trees, canopy, canopy_h, canopy_detail, clump, g, spec.seed)
    canopy_n = canopy_normals(canopy_h, canopy, g)
    surface_cm = _to_cm(surface_h)
    del surface_h
    canopy_cm = _to_cm(canopy_h)
    del canopy_h
    return Layout(
        spec=spec,
        objects=objects,
        material=material,
        canopy=canopy,
        surface_height_cm=surface_cm,
        canopy_height_cm=canopy_cm,
        surface_normal_xy=surface_n,
        canopy_normal_xy=canopy_n,
        ground_detail=detail,
        canopy_detail=canopy_detail,
        _cache={"noise": (ground_noise, clump)},
    )


def deciduous_shrub(center_m: tuple[float, float]) -> bool:
    """Whether the shrub standing at ``center_m`` is deciduous (about half are; a hash of the spot,
    so every epoch agrees on a shrub without a random stream of its own)."""
    x, y = round(center_m[0] * 100.0), round(center_m[1] * 100.0)
    return ((x * 73856093) ^ (y * 19349663)) % 100 < 50


def _draw_pool(material: np.ndarray, pool: Pool, g: float) -> None:
    if pool.shape == "rect":
        fill_polygon(
            material,
            rect_corners(pool.center_m, pool.half_length_m, pool.half_width_m, pool.angle_rad),
            g,
            int(Material.POOL_WATER),
        )
        return
    # Kidney: two overlapping discs of different size along the pool's axis.
    c, s = math.cos(pool.angle_rad), math.sin(pool.angle_rad)
    for t, r in ((-0.45, 0.95), (0.5, 0.8)):
        centre = (
            pool.center_m[0] + c * t * pool.half_length_m,
            pool.center_m[1] + s * t * pool.half_length_m,
        )
        fill_circle(material, centre, r * pool.half_width_m * 1.1, g, int(Material.POOL_WATER))


def _mowing_stripes(detail: np.ndarray, material: np.ndarray, lot: Lot, g: float, seed: int) -> None:
    """Alternating light/dark mowing bands (0.7-1.1 m) across the lot's lawn, in place."""
    poly = np.asarray(lot.polygon_m)
    c0 = max(0, int(poly[:, 0].min() / g))
    c1 = min(material.shape[1], int(poly[:, 0].max() / g) + 2)
    r0 = max(0, int(poly[:, 1].min() / g))
    r1 = min(material.shape[0], int(poly[:, 1].max() / g) + 2)
    if r0 >= r1 or c0 >= c1:
        return
    rng = np.random.default_rng(np.random.SeedSequence([seed, 5, lot.index]))
    if rng.random() < 0.25:
        return  # not every lawn shows stripes
    angle = lot.angle_rad + float(rng.choice([0.0, math.pi / 2, math.pi / 4]))
    period = float(rng.uniform(1.4, 2.2))
    x = (np.arange(c0, c1, dtype=np.float32) + 0.5) * g
    y = (np.arange(r0, r1, dtype=np.float32) + 0.5) * g
    proj = x[None, :] * math.cos(angle) + y[:, None] * math.sin(angle)
    stripes = np.tanh(3.0 * np.cos(proj * (2 * math.pi / period))) * float(rng.uniform(10.0, 22.0))
    lawn = material[r0:r1, c0:c1] == lawn_material(lot.lawn_variant)
    window = detail[r0:r1, c0:c1]
    window[lawn] = np.clip(window[lawn].astype(np.float32) * 0.7 + stripes[lawn], -127, 127).astype(np.int8)


# --- change over time --------------------------------------------------------------------------


def apply_change(spec: LayoutSpec, objects: LayoutObjects, change: ChangeSpec) -> LayoutObjects:
    """Objects after ``change``: cars moved, houses built/demolished, trees grown (seeded)."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 99, change.seed]))
    cars = list(objects.cars)
    buildings = list(objects.buildings)
    paved = list(objects.paved)
    lots = list(objects.lots)
    trees = list(objects.trees)
    sites = list(objects.construction_sites)
    # Houses: build on vacant lots or demolish (a construction site of bare soil remains).
    court_lots = {court.lot for court in objects.courts}
    vacant = [lot for lot in lots if lot.vacant and lot.index not in court_lots]
    houses = [b for b in buildings if b.kind == "house"]
    rng.shuffle(vacant)  # type: ignore[arg-type]
    next_building = max((b.index for b in buildings), default=-1) + 1
    for _ in range(change.changed_houses):
        if vacant and (rng.random() < 0.5 or not houses):
            lot = vacant.pop()
            new, plan = generate_house(lot, next_building, rng)
            if plan is None:
                continue
            next_building += len(new)
            buildings.extend(new)
            frame = lot_frame(lot)
            paved.append(
                Paved(
                    frame.quad(plan.garage_u0 + 0.2, plan.garage_u1 - 0.2, -0.25, plan.garage_v_front),
                    int(Material.DRIVEWAY_CONCRETE),
                    lot.index,
                )
            )
            lots[lot.index] = dataclasses.replace(lot, vacant=False)
        elif houses:
            victim = houses.pop(int(rng.integers(0, len(houses))))
            buildings = [b for b in buildings if not (b.lot == victim.lot and b.kind == "house")]
            pts = np.concatenate(
                [
                    rect_corners(p.center_m, p.half_length_m + 1.5, p.half_width_m + 1.5, p.angle_rad)
                    for p in victim.parts
                ]
            )
            hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2)
            sites.append(tuple((float(x), float(y)) for x, y in hull))
            cars = [c for c in cars if cv2.pointPolygonTest(hull.reshape(-1, 1, 2), c.center_m, False) < 0]
    # Cars: some leave, as many arrive in free slots (driveways or curbs), never parked where
    # the map's car of that slot stood (``cars.repark_offset_m``).
    n_move = round(change.moved_cars_fraction * len(cars))
    if n_move:
        order = rng.permutation(len(cars))
        leaving = set(int(i) for i in order[:n_move])
        cars = [c for i, c in enumerate(cars) if i not in leaving]
        taken = np.asarray([c.center_m for c in cars]).reshape(-1, 2)
        free = [
            (k, s)
            for k, s in enumerate(objects.parking_slots)
            if taken.size == 0 or np.min(np.hypot(*(taken - s.center_m).T)) > 2.0
        ]
        site_polys = [np.asarray(s, dtype=np.float32).reshape(-1, 1, 2) for s in sites]
        free = [
            (k, s) for k, s in free if all(cv2.pointPolygonTest(p, s.center_m, False) < 0 for p in site_polys)
        ]
        next_car = max((c.index for c in objects.cars), default=-1) + 1
        spots = map_car_spots_m(spec.seed, objects.parking_slots)
        for j in rng.permutation(len(free))[:n_move]:
            _, slot = free[int(j)]
            cars.append(make_car(next_car, slot, rng, along_m=repark_offset_m(slot, rng, spots)))
            next_car += 1
    if change.tree_growth_m != 0.0:
        trees = [
            dataclasses.replace(
                t,
                radius_m=round(max(0.5, t.radius_m + change.tree_growth_m), 3),
                height_m=round(max(1.5, t.height_m + 1.2 * change.tree_growth_m), 3),
            )
            for t in trees
        ]
    changed = dataclasses.replace(
        objects,
        buildings=tuple(buildings),
        paved=tuple(paved),
        lots=tuple(lots),
        trees=tuple(trees),
        cars=tuple(cars),
        construction_sites=tuple(sites),
    )
    # Another day: the garden clutter stands elsewhere (or is put away, or out).
    day = CHANGE_DAY + change.seed
    return dataclasses.replace(
        changed, clutter=draw_clutter(spec.seed, changed, day, 0.0, DEFAULT_EPOCH_MODEL.day)
    )


__all__ = [
    "CHANGE_DAY",
    "LAYOUT_FORMAT_VERSION",
    "MAP_DAY",
    "Layout",
    "apply_change",
    "generate_layout",
    "make_noise",
    "rasterize",
]
