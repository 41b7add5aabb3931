"""What the camera sees of a world: the flat ground mosaic, or the 3D scene (issue 14).

``scene="flat"``: the condition's mosaic on the ground plane (a true orthophoto: roofs and crowns
painted on the ground). ``scene="3d"``: houses, trees and cars as geometry over the ground that
lies under them (``uasnav.world.procedural.scene3d``): roofs lean away from the optical axis,
walls show towards the frame edges, crowns hide what is under them, and all of it moves with
the vehicle. A procedural world has its layout; an imagery world gets buildings from a
``buildings.geojson`` in its folder (``uasnav.world.buildings``); a world with neither stays
flat, with a warning.

The ``warp`` renderer is the exact fast path of flat ground and ignores 3D geometry: a 3D scene
refuses it (:class:`SimError`). TinyRenderer draws the 3D scene like EGL, several times slower.

A 3D scene is built once per (world, condition, options) and cached in a content-addressed
folder beside the baked flat grounds (``uasnav.sim.ground_mesh.default_cache_dir()``:
``$UASNAV_CACHE/ground``, the one cache):
``scene.json`` is written last, so an interrupted build is rebuilt.

:class:`SceneRenderer` renders camera frames of a world at given poses without a vehicle (for
the vision benchmark and tests): ``SceneRenderer(world, "summer-noon-clear", scene="3d").view(east, north)``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import SimError
from uasnav.frames import quat_wxyz_from_euler_rpy, yaw_enu_from_ned
from uasnav.sim import pybullet_scene
from uasnav.sim.ground_mesh import (
    GroundMesh,
    GroundTexture,
    ObjectMesh,
    bake_ground_mesh,
    bake_object_tiles,
    default_cache_dir,
    ground_texture_of,
    prune_cache,
    read_ground_mesh,
    read_object_tiles,
    staged_directory,
)
from uasnav.sim.state import Frame, VehicleState

logger = logging.getLogger(__name__)

SceneKind = Literal["flat", "3d"]
SCENES: tuple[str, ...] = get_args(SceneKind)
#: What a config may ask for: a scene, or ``auto`` (:func:`flown_scene`).
SceneChoice = Literal["auto", "flat", "3d"]
SCENE_CHOICES: tuple[str, ...] = get_args(SceneChoice)
#: Bumped whenever the same world and condition bake a different 3D scene. 2: epochs are their
#: own layout in 3D (meshes.flight_layout); 3: bare crowns keep their twig lace on the ground;
#: 4: worlds of builder version 3 (days, seasons, the map an orthophoto: its ground rendered unleaned).
SCENE3D_VERSION = 4


@dataclass(frozen=True)
class PreparedScene:
    """A scene ready to load: baked ground (and objects), and the flat texture ``warp`` samples.

    A 3D scene's camera warps its ground (``ground_texture``: the ground under the objects, at
    the bake's GSD) and rasterises only the objects over it (``ground_by_warp``): the exact
    homography of flat ground is ~2 ms, drawing it with EGL on a CPU ~10 ms more per frame.
    """

    kind: SceneKind
    ground_texture: GroundTexture | None  # the texture of the ground (what warp samples)
    ground: GroundMesh | None  # None with the warp renderer
    objects: ObjectMesh | None  # 3D only
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def ground_by_warp(self) -> bool:
        """Whether a camera warps the ground and draws only the objects (3D scenes)."""
        return self.kind == "3d" and self.ground_texture is not None

    @property
    def triangle_count(self) -> int:
        ground = 2 * len(self.ground.tiles) if self.ground is not None else 0
        return ground + (self.objects.triangle_count if self.objects is not None else 0)


def check_scene(scene: str, renderer: str) -> None:
    """Refuse an unknown scene choice, and ``warp`` with a 3D scene (it ignores 3D geometry)."""
    if scene not in SCENE_CHOICES:
        raise SimError(f"unknown scene {scene!r}; choose one of {', '.join(SCENE_CHOICES)}")
    if scene == "3d" and renderer == "warp":
        raise SimError(
            "renderer 'warp' draws flat ground only (the exact ground homography) and ignores 3D geometry; "
            "use renderer egl, tiny or auto with scene '3d', or scene 'flat' with warp"
        )


def _camera_texture_gsd_m(texture: GroundTexture) -> float:
    from uasnav.sim.camera import DEFAULT_ALTITUDE_M, CameraConfig

    # Texels finer than the camera sees at the default altitude are never drawn.
    return max(texture.gsd_m, CameraConfig().intrinsics.gsd_m(DEFAULT_ALTITUDE_M))


def prepare_scene(
    world: Any,
    condition: Any = None,
    *,
    scene: SceneChoice | str = "flat",
    renderer: str = "egl",
    mesh_options: Any = None,
    cache_root: str | Path | None = None,
) -> PreparedScene:
    """Bake (or find in the cache) what ``renderer`` needs to draw ``world`` under ``condition``.

    ``renderer`` is the resolved renderer of the scene the result will be loaded into.
    """
    check_scene(scene, renderer)
    if scene == "auto":
        scene = flown_scene(world, scene, renderer)
    if scene == "3d":
        source = scene_source(world)
        if source is None:
            logger.warning(
                "world %r has no procedural layout and no buildings.geojson: the 3D scene is its flat ground",
                getattr(world, "name", world),
            )
        else:
            return _prepare_3d(world, condition, source, mesh_options, cache_root)
    mosaic = world.mosaic(condition)
    texture = GroundTexture.from_mosaic(mosaic)
    if renderer == "warp":
        return PreparedScene("flat", texture, None, None)
    mesh = bake_ground_mesh(texture, texture_gsd_m=_camera_texture_gsd_m(texture))
    return PreparedScene("flat", texture, mesh, None)


def scene_source(world: Any) -> str | None:
    """Where a world's 3D objects come from: ``"layout"``, ``"buildings"`` (GeoJSON), or None."""
    if getattr(world, "has_layout", False):
        return "layout"
    root = getattr(world, "root", None)
    if root is not None and (Path(root) / "buildings.geojson").is_file():
        return "buildings"
    return None


def flown_scene(world: Any, scene: SceneChoice | str, renderer: str = "auto") -> SceneKind:
    """The scene a camera over ``world`` really draws: ``"3d"`` only where the world has 3D objects.

    An imagery world without ``buildings.geojson`` has nothing to extrude, so a 3D request is
    flown flat (and can then use the exact ``warp`` renderer). ``auto`` (the default of missions
    and ``uasnav sim``) is 3D for a procedural world, whose layout gives every house, tree and
    car, and flat otherwise: an imagery world's footprints are extruded over an orthophoto that
    still shows their roofs, a coarser model that is flown only when asked for (``3d``). With the
    ``warp`` renderer, which draws flat ground only, ``auto`` is flat.
    """
    check_scene(scene, renderer)
    if scene == "auto":
        return "3d" if renderer != "warp" and scene_source(world) == "layout" else "flat"
    return "3d" if scene == "3d" and scene_source(world) is not None else "flat"


def scene_key(world: Any, condition: Any, source: str, options: Any) -> str:
    """The cache key of a 3D scene: the world, and everything of the condition but its name and image effects.

    The scene is baked from the condition's mosaic and layout, so it is keyed on the same
    identity as the world's mosaics (``uasnav.world.builder.ground_key``) and on every other
    field of the condition except the per-frame image effects (applied after rendering) and the
    name (conditions that differ only in haze or noise share one bake). A condition that changes
    the ground or the layout in any way — another season, a change over time, a later epoch —
    gets its own scene.
    """
    from uasnav.world.builder import ground_key

    perturbation = world.resolve_condition(condition)
    h = hashlib.blake2b(digest_size=12)
    h.update(f"uasnav-scene3d-{SCENE3D_VERSION}-{source}".encode())
    root = Path(world.root)
    h.update((root / "world.json").read_bytes())
    if source == "buildings":
        h.update((root / "buildings.geojson").read_bytes())
    h.update(ground_key(perturbation).encode())
    h.update(perturbation.model_dump_json(exclude={"name", "image"}).encode())
    h.update(repr(options).encode())
    return h.hexdigest()


def _read_scene(directory: Path) -> PreparedScene | None:
    """A complete 3D scene bake in ``directory`` (its ``scene.json`` is written last), or None."""
    manifest_path = directory / "scene.json"
    if not manifest_path.is_file():
        return None
    ground = read_ground_mesh(directory / "ground")
    objects = read_object_tiles(directory / "objects")
    if ground is None or objects is None:
        return None
    info = json.loads(manifest_path.read_text(encoding="utf-8"))
    manifest_path.touch()  # recently used: pruning keeps it
    return PreparedScene("3d", ground_texture_of(ground), ground, objects, {**info, "cached": True})


def _prepare_3d(
    world: Any, condition: Any, source: str, options: Any, cache_root: str | Path | None
) -> PreparedScene:
    from uasnav.world.procedural.meshes import MeshOptions

    options = options if options is not None else MeshOptions()
    key = scene_key(world, condition, source, options)
    directory = Path(cache_root) if cache_root is not None else default_cache_dir()
    directory = directory / f"scene3d-{key}"
    cached = _read_scene(directory)
    if cached is not None:
        logger.debug("reusing the 3D scene in %s", directory)
        return cached
    started = time.perf_counter()
    if directory.exists():
        shutil.rmtree(directory, ignore_errors=True)  # an incomplete bake left by an older version
    perturbation = world.resolve_condition(condition)
    mosaic = world.mosaic(condition)
    flat = GroundTexture.from_mosaic(mosaic)
    origin = world.georef
    if source == "layout":
        from uasnav.world.procedural.scene3d import build_scene_3d

        built = build_scene_3d(
            world.layout(),
            perturbation.ground,
            flat.image_rgb,
            latitude_deg=origin.latitude_deg,
            longitude_deg=origin.longitude_deg,
            top_left_enu_m=(flat.top_left_east_m, flat.top_left_north_m),
            options=options,
        )
        ground_rgb, tiles, counts, steps = (
            built.ground_rgb,
            built.meshes.tiles,
            built.meshes.counts,
            built.build_s,
        )
    else:
        from uasnav.world.buildings import building_meshes, load_buildings

        footprints = load_buildings(Path(world.root) / "buildings.geojson", origin)
        meshes = building_meshes(
            footprints, flat.image_rgb, flat.gsd_m, (flat.top_left_east_m, flat.top_left_north_m), options
        )
        ground_rgb, tiles, counts, steps = flat.image_rgb, meshes.tiles, meshes.counts, {}
    texture = GroundTexture(
        np.ascontiguousarray(ground_rgb), flat.gsd_m, flat.top_left_east_m, flat.top_left_north_m
    )
    t0 = time.perf_counter()
    # Baked beside the cache entry and renamed into place: concurrent bakes of one key (two
    # sweep workers, conditions sharing a ground) never see each other's half-written files.
    with staged_directory(directory) as staging:
        bake_ground_mesh(texture, staging / "ground", texture_gsd_m=_camera_texture_gsd_m(texture))
        objects = bake_object_tiles(tiles, staging / "objects")
        steps = {**steps, "bake": time.perf_counter() - t0}
        info = {
            "scene3d_version": SCENE3D_VERSION,
            "source": source,
            "condition": perturbation.name,
            "counts": counts,
            "object_triangles": objects.triangle_count,
            "object_bodies": len(objects.tiles),
            "build_s": round(time.perf_counter() - started, 3),
            "steps_s": {k: round(v, 3) for k, v in steps.items()},
        }
        (staging / "scene.json").write_text(json.dumps(info, indent=1), encoding="utf-8")
    baked = _read_scene(directory)
    if baked is None:
        raise SimError(
            f"the 3D scene bake in {directory} is incomplete after baking; delete the folder and retry"
        )
    if cache_root is None:
        prune_cache()
    logger.info(
        "built the 3D scene of %r (%s) in %.1f s: %d object triangles in %d bodies",
        getattr(world, "name", "?"),
        perturbation.name,
        info["build_s"],
        info["object_triangles"],
        info["object_bodies"],
    )
    return dataclasses.replace(baked, info={**info, "cached": False})


def load_scene(
    scene: pybullet_scene.PyBulletScene, prepared: PreparedScene, *, ground_meshes: bool | None = None
) -> list[int]:
    """Load a prepared scene's bodies into a PyBullet scene; returns their ids.

    ``ground_meshes``: load the ground as meshes too (default: unless the camera warps it,
    ``prepared.ground_by_warp``; a renderer that draws everything itself passes True).
    """
    if prepared.kind == "3d":
        check_scene("3d", scene.renderer)
        if scene.renderer == "tiny":
            logger.warning(
                "TinyRenderer draws the 3D scene (%d triangles) in software: expect frames several times slower than EGL",
                prepared.triangle_count,
            )
    bodies: list[int] = []
    with_ground = not prepared.ground_by_warp if ground_meshes is None else ground_meshes
    if prepared.ground is not None and with_ground:
        bodies += pybullet_scene.load_ground(scene, prepared.ground)
    if prepared.objects is not None:
        bodies += pybullet_scene.load_ground(scene, prepared.objects)
    return bodies


def nadir_state(
    east_m: float,
    north_m: float,
    *,
    altitude_m: float = 60.0,
    heading_ned_rad: float = 0.0,
    time_s: float = 0.0,
) -> VehicleState:
    """A level vehicle hovering at a pose (the camera then looks straight down, image up = heading)."""
    q = quat_wxyz_from_euler_rpy(0.0, 0.0, yaw_enu_from_ned(heading_ned_rad))
    return VehicleState(
        time_s=time_s,
        position_enu_m=(float(east_m), float(north_m), float(altitude_m)),
        velocity_enu_m_s=(0.0, 0.0, 0.0),
        quat_enu_flu_wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        angular_velocity_flu_rad_s=(0.0, 0.0, 0.0),
        on_ground=False,
    )


class SceneRenderer:
    """A world's camera view at any pose, without a vehicle: one PyBullet scene, kept open.

    ``effects=True`` applies the condition's image effects (seeded by ``seed``); frames are then
    byte-identical for a seed and a sequence of poses on the same renderer. Only one EGL scene
    can exist per process: close this one (or use it as a context manager) before another.
    """

    def __init__(
        self,
        world: Any,
        condition: Any = None,
        *,
        scene: SceneKind | str = "3d",
        renderer: str = "auto",
        camera: Any = None,
        effects: bool = True,
        seed: int = 0,
        mesh_options: Any = None,
        cache_root: str | Path | None = None,
    ) -> None:
        from uasnav.sim.camera import CameraConfig, DownwardCamera

        check_scene(scene, renderer)
        self.world = world
        self.pyscene = pybullet_scene.connect(renderer)
        try:
            self.prepared = prepare_scene(
                world,
                condition,
                scene=scene,
                renderer=self.pyscene.renderer,
                mesh_options=mesh_options,
                cache_root=cache_root,
            )
            load_scene(self.pyscene, self.prepared)
            image_effects = world.resolve_condition(condition).image if effects else None
            self.camera = DownwardCamera(
                self.pyscene,
                camera if camera is not None else CameraConfig(),
                ground=self.prepared.ground_texture,
                effects=image_effects,
                seed=seed,
                ground_by_warp=self.prepared.ground_by_warp,
            )
        except BaseException:
            pybullet_scene.disconnect(self.pyscene)
            raise

    @property
    def renderer(self) -> str:
        return self.pyscene.renderer

    def render(self, state: VehicleState) -> Frame:
        """The frame of a vehicle state (BGR, effects applied when enabled)."""
        return self.camera.render(state)

    def view(
        self, east_m: float, north_m: float, *, altitude_m: float = 60.0, heading_ned_rad: float = 0.0
    ) -> NDArray[np.uint8]:
        """The BGR frame of a level camera at ``altitude_m`` over ``(east_m, north_m)`` facing ``heading_ned_rad``."""
        if not (math.isfinite(east_m) and math.isfinite(north_m) and altitude_m > 0):
            raise SimError(f"bad pose: east {east_m!r} m, north {north_m!r} m, altitude {altitude_m!r} m")
        state = nadir_state(east_m, north_m, altitude_m=altitude_m, heading_ned_rad=heading_ned_rad)
        return np.asarray(self.camera.render(state).image_bgr, dtype=np.uint8)

    def close(self) -> None:
        pybullet_scene.disconnect(self.pyscene)

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SceneFrames:
    """Frames of a world's conditions at any pose, from its flat or 3D scene: the vision benchmark's renderer.

    Called as the benchmark's ``FrameRenderer``: ``frames(east_m, north_m, heading_ned_rad,
    footprint_scale, condition, rng)`` renders a level camera whose ground footprint is the
    landmark tile's x ``footprint_scale`` (the tile's pixel size, the default camera's field of
    view: 60 m for the 96 m x 72 m tile), then applies the condition's image effects drawn from
    ``rng`` exactly as the benchmark's flat frames get them, so flat and 3D frames differ only
    in what the camera sees. One PyBullet scene is open at a time (one EGL scene per process):
    a new condition closes the previous one, so conditions are best rendered one after another.
    """

    def __init__(
        self,
        world: Any,
        tile_footprint_m: tuple[float, float],
        tile_size_px: tuple[int, int],
        *,
        scene: SceneKind | str = "3d",
        renderer: str = "auto",
        mesh_options: Any = None,
        cache_root: str | Path | None = None,
    ) -> None:
        from uasnav.sim.camera import CameraConfig

        check_scene(scene, renderer)
        self.world = world
        self.scene = scene
        self.renderer = renderer
        self.camera = CameraConfig(width_px=int(tile_size_px[0]), height_px=int(tile_size_px[1]))
        focal_px = self.camera.intrinsics.focal_px
        #: the altitude at which the camera's footprint is exactly the tile's
        self.tile_altitude_m = float(tile_footprint_m[0]) * focal_px / self.camera.width_px
        self._mesh_options = mesh_options
        self._cache_root = cache_root
        self._condition: str | None = None
        self._views: SceneRenderer | None = None
        self._effects: Any = None

    def _open(self, condition: str) -> SceneRenderer:
        if self._views is None or self._condition != condition:
            self.close()
            self._views = SceneRenderer(
                self.world,
                condition,
                scene=self.scene,
                renderer=self.renderer,
                camera=self.camera,
                effects=False,
                mesh_options=self._mesh_options,
                cache_root=self._cache_root,
            )
            self._condition = condition
            self._effects = self.world.resolve_condition(condition).image
        return self._views

    def __call__(
        self,
        east_m: float,
        north_m: float,
        heading_ned_rad: float,
        footprint_scale: float,
        condition: str,
        rng: np.random.Generator,
    ) -> NDArray[np.uint8]:
        from uasnav.image_effects import apply_image_effects

        views = self._open(condition)
        bgr = views.view(
            east_m,
            north_m,
            altitude_m=self.tile_altitude_m * footprint_scale,
            heading_ned_rad=heading_ned_rad,
        )
        return apply_image_effects(bgr, self._effects, rng, order="bgr")

    def close(self) -> None:
        if self._views is not None:
            self._views.close()
            self._views = None
            self._condition = None


class CroppedSceneFrames:
    """A :class:`SceneFrames`' frames cut to their centre ``size_px`` (the same metres per pixel)."""

    def __init__(self, frames: SceneFrames, size_px: tuple[int, int]) -> None:
        self.frames = frames
        self.size_px = (int(size_px[0]), int(size_px[1]))

    def __call__(
        self,
        east_m: float,
        north_m: float,
        heading_ned_rad: float,
        footprint_scale: float,
        condition: str,
        rng: np.random.Generator,
    ) -> NDArray[np.uint8]:
        full = self.frames(east_m, north_m, heading_ned_rad, footprint_scale, condition, rng)
        h, w = full.shape[:2]
        cw, ch = self.size_px
        x0, y0 = (w - cw) // 2, (h - ch) // 2
        return np.ascontiguousarray(full[y0 : y0 + ch, x0 : x0 + cw])

    def close(self) -> None:
        self.frames.close()


def render_views(
    world: Any,
    poses: list[tuple[float, float, float]],
    condition: Any = None,
    *,
    scene: SceneKind | str = "3d",
    renderer: str = "auto",
    altitude_m: float = 60.0,
    effects: bool = True,
    seed: int = 0,
) -> list[NDArray[np.uint8]]:
    """BGR frames of ``world`` at ``poses`` ``[(east_m, north_m, heading_ned_rad), ...]`` (deterministic per seed)."""
    with SceneRenderer(world, condition, scene=scene, renderer=renderer, effects=effects, seed=seed) as views:
        return [views.view(e, n, altitude_m=altitude_m, heading_ned_rad=h) for e, n, h in poses]


__all__ = [
    "SCENE3D_VERSION",
    "SCENES",
    "SCENE_CHOICES",
    "CroppedSceneFrames",
    "PreparedScene",
    "SceneChoice",
    "SceneFrames",
    "SceneKind",
    "SceneRenderer",
    "check_scene",
    "flown_scene",
    "load_scene",
    "nadir_state",
    "prepare_scene",
    "render_views",
    "scene_key",
    "scene_source",
]
