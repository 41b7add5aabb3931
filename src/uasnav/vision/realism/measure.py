"""The measurement: seeded poses, frames, and the synthetic and real rows of verified-inlier ratios.

* **Synthetic** rows: frames are exact nadir views of a condition's ground (``Mosaic.view``)
  with the condition's image effects, at seeded poses around seeded landmarks, matched against
  the landmark's reference tile (epoch 0); the baseline is ``reference`` at epoch 0.
* **Real** rows: tiles cut from the reference date on a lattice over the area all dates cover,
  frames cut from the other date at the same seeded poses (co-registered mosaics loaded by
  ``uasnav.vision.bench.sources``, years from the file names there).

Both yield each row as soon as it is measured, so an interrupted run keeps what it measured.
"""

from __future__ import annotations

import functools
import itertools
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError
from uasnav.vision.bench.sources import common_area_enu_m, load_coregistered, year_from_name
from uasnav.vision.features import Features
from uasnav.vision.realism.config import RealismConfig
from uasnav.vision.realism.matchers import Matcher, chance_inliers, median, ratio_to
from uasnav.vision.realism.recognition import RecognitionFrame, RecognitionProbe
from uasnav.vision.realism.rows import RealismRow
from uasnav.world.mosaic import Mosaic

Progress = Callable[[str], None]
#: ``(world, tile footprint m, tile size px) -> FrameRenderer`` (closable): how 3D frames are
#: rendered (``uasnav.vision.bench.sources.FrameRenderer``; installed by ``uasnav.missions``).
SceneFramesFactory = Callable[[Any, tuple[float, float], tuple[int, int]], Any]


@dataclass(frozen=True)
class Pose:
    """A frame's pose around a tile centre: offset (m), heading (rad), footprint scale."""

    center_east_m: float
    center_north_m: float
    offset_east_m: float
    offset_north_m: float
    heading_ned_rad: float
    scale: float


def draw_poses(
    centres_m: Sequence[tuple[float, float]],
    count: int,
    footprint_m: tuple[float, float],
    config: RealismConfig,
    rng: np.random.Generator,
) -> list[Pose]:
    """``count`` poses cycling over ``centres_m`` (each jittered by fractions of the footprint)."""
    poses = []
    for i in range(count):
        east, north = centres_m[i % len(centres_m)]
        poses.append(
            Pose(
                east,
                north,
                float(rng.uniform(-1, 1)) * config.offset_fraction * footprint_m[0],
                float(rng.uniform(-1, 1)) * config.offset_fraction * footprint_m[1],
                math.radians(float(rng.uniform(-1, 1)) * config.heading_deg),
                1.0 + float(rng.uniform(-1, 1)) * config.scale_jitter,
            )
        )
    return poses


def pose_reach_m(footprint_m: tuple[float, float], config: RealismConfig) -> tuple[float, float]:
    """Half extents (east, north) a jittered frame may cover around its tile centre."""
    h = math.radians(config.heading_deg)
    s = 1.0 + config.scale_jitter
    w, d = footprint_m[0] / 2.0, footprint_m[1] / 2.0
    return (
        s * (w * math.cos(h) + d * math.sin(h)) + config.offset_fraction * footprint_m[0],
        s * (w * math.sin(h) + d * math.cos(h)) + config.offset_fraction * footprint_m[1],
    )


def frame_of(
    mosaic: Mosaic, pose: Pose, footprint_m: tuple[float, float], size_px: tuple[int, int]
) -> NDArray[np.uint8]:
    """RGB view of ``mosaic`` at ``pose`` (``size_px`` pixels over the scaled footprint)."""
    return mosaic.view(
        pose.center_east_m + pose.offset_east_m,
        pose.center_north_m + pose.offset_north_m,
        heading_ned_rad=pose.heading_ned_rad,
        footprint_m=(footprint_m[0] * pose.scale, footprint_m[1] * pose.scale),
        size_px=size_px,
    )


def synthetic_tiles(
    world: Any, config: RealismConfig
) -> tuple[tuple[int, int], tuple[float, float], Callable[[Any], NDArray[np.uint8]]]:
    """(tile size px, tile footprint m, landmark -> reference tile) of the synthetic rows.

    The world's own matching tiles; with ``config.tile_px`` of another size, tiles of that many
    pixels at the same ground sample distance (a smaller or larger footprint, as ``--tile-px``
    gives real mosaics), cut from the world's reference mosaic as the world's own tiles are; with
    ``config.synthetic_gsd_m``, at that ground sample distance (a real pair's footprints).
    """
    first = world.landmark_tile(world.grid.landmarks[0])
    world_px = (int(first.shape[1]), int(first.shape[0]))
    world_footprint = (
        float(world.tile_spec.match_footprint_m[0]),
        float(world.tile_spec.match_footprint_m[1]),
    )
    world_gsd_m = world_footprint[0] / world_px[0]
    gsd_m = world_gsd_m if config.synthetic_gsd_m is None else float(config.synthetic_gsd_m)
    if (config.tile_px is None or tuple(config.tile_px) == world_px) and gsd_m == world_gsd_m:
        return world_px, world_footprint, world.landmark_tile
    tile_px = world_px if config.tile_px is None else (int(config.tile_px[0]), int(config.tile_px[1]))
    footprint = (tile_px[0] * gsd_m, tile_px[1] * gsd_m)
    reference = world.mosaic(getattr(world, "reference_condition", "reference"))

    def tile_of(landmark: Any) -> NDArray[np.uint8]:
        east, north = landmark.center_enu_m
        return reference.view(east, north, footprint_m=footprint, size_px=tile_px)

    return tile_px, footprint, tile_of


def synthetic_rows(
    world: Any,
    config: RealismConfig,
    *,
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
) -> list[RealismRow]:
    """Rows of every matcher x condition x epoch of ``world`` (see the module docstring)."""
    return list(iter_synthetic_rows(world, config, progress=progress, metadata=metadata))


def iter_synthetic_rows(
    world: Any,
    config: RealismConfig,
    *,
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
    stop: threading.Event | None = None,
    scene_frames: SceneFramesFactory | None = None,
) -> Iterator[RealismRow]:
    """:func:`synthetic_rows`, each condition's rows as soon as they are measured (the baseline first).

    ``config.scenes`` with ``"3d"``: every cell also from the simulator's 3D camera, rendered by
    ``scene_frames(world, footprint_m, size_px)`` (a ``FrameRenderer``, e.g.
    ``uasnav.sim.world_scene.SceneFrames``: the vision package never imports the simulator), at
    the same poses with the same image effects; the ratio is always to the flat baseline (the
    map's own imagery). Once ``stop`` is set it ends early, after the frame it is on (see
    :func:`run_realism`).
    """
    from uasnav.image_effects import apply_image_effects
    from uasnav.perturbation import epoch_name, split_epoch

    for name in config.conditions:
        _, years = split_epoch(name)
        if years:
            raise ConfigError(
                f"--conditions names the season/time/weather part only; got {name!r} (use --epochs)"
            )
        world.resolve_condition(name)  # a clear error for an unknown name, before any work
    if "3d" in config.scenes and scene_frames is None:
        raise ConfigError(
            "--scene 3d renders frames with the simulator's camera: run it through the uasnav command "
            "(uasnav bench realism), which installs the renderer"
        )
    grid = world.grid
    tile_px, footprint, tile_of = synthetic_tiles(world, config)
    root = np.random.SeedSequence([config.seed, 13])
    pose_rng, effects_seed = (np.random.default_rng(s) for s in root.spawn(2))
    order = pose_rng.permutation(grid.size)
    landmarks = [grid.landmarks[int(i)] for i in order[: min(config.frames, grid.size)]]
    poses = draw_poses([lm.center_enu_m for lm in landmarks], config.frames, footprint, config, pose_rng)  # type: ignore[arg-type]
    frame_landmarks = [landmarks[i % len(landmarks)] for i in range(config.frames)]
    matchers = [Matcher(name) for name in config.matchers]
    tiles = {m.name: {lm.id: m.extract(np.asarray(tile_of(lm))) for lm in landmarks} for m in matchers}
    probe = _world_probe(world, config, landmarks, tile_of, footprint, tile_px)
    flat_cells = [("reference", 0)] + [
        (c, n) for c in config.conditions for n in config.epochs if (c, n) != ("reference", 0)
    ]
    cells = [("flat", c, n) for c, n in flat_cells]
    if "3d" in config.scenes:
        cells += [("3d", c, n) for c in config.conditions for n in config.epochs]
    inliers: dict[tuple[str, str, str, int], list[int]] = {}
    meta = metadata if metadata is not None else {}
    meta.setdefault("chance_inliers", {})
    renderer: Any = None
    try:
        for scene, condition, years in cells:
            if _stopped(stop):
                return
            name = epoch_name(condition, years)
            start = time.perf_counter()
            effects = world.resolve_condition(name).image
            effects_rng = np.random.default_rng(effects_seed.integers(1 << 62))
            frames_rgb = []
            if scene == "flat":
                mosaic = world.mosaic(name)
                rendered_s = time.perf_counter() - start
                for pose in poses:
                    if _stopped(stop):
                        return
                    rgb = frame_of(mosaic, pose, footprint, tile_px)  # type: ignore[arg-type]
                    if not effects.is_identity:
                        bgr = apply_image_effects(
                            np.ascontiguousarray(rgb[..., ::-1]), effects, effects_rng, order="bgr"
                        )
                        rgb = np.ascontiguousarray(bgr[..., ::-1])
                    frames_rgb.append(rgb)
            else:
                if renderer is None:
                    assert scene_frames is not None  # checked above
                    renderer = scene_frames(world, footprint, tile_px)  # type: ignore[arg-type]
                for pose in poses:
                    if _stopped(stop):
                        return
                    bgr = renderer(
                        pose.center_east_m + pose.offset_east_m,
                        pose.center_north_m + pose.offset_north_m,
                        pose.heading_ned_rad,
                        pose.scale,
                        name,
                        effects_rng,
                    )
                    frames_rgb.append(np.ascontiguousarray(bgr[..., ::-1]))
                rendered_s = time.perf_counter() - start
            for m in matchers:
                if _stopped(stop):
                    return
                inliers[(m.name, scene, condition, years)] = [
                    m.inliers(m.extract(frame), tiles[m.name][lm.id])
                    for frame, lm in zip(frames_rgb, frame_landmarks, strict=True)
                ]
                if (scene, condition, years) == ("flat", "reference", 0):
                    meta["chance_inliers"][f"synthetic:{m.name}"] = chance_inliers(
                        m, [tiles[m.name][lm.id] for lm in frame_landmarks], frames_rgb
                    )
            rate = None
            if probe is not None:
                rate = probe.rate(
                    [
                        RecognitionFrame(
                            np.ascontiguousarray(rgb[..., ::-1]),
                            lm.id,
                            _candidates(grid, lm),
                            pose.heading_ned_rad,
                            footprint[0] * pose.scale / tile_px[0],
                        )
                        for rgb, lm, pose in zip(frames_rgb, frame_landmarks, poses, strict=True)
                    ]
                )
            if progress is not None:
                progress(
                    (f"{name}: " if scene == "flat" else f"{name} ({scene}): ")
                    + ", ".join(
                        f"{m.name} {median(inliers[(m.name, scene, condition, years)]):.0f}" for m in matchers
                    )
                    + " median inliers"
                    + (
                        f", {probe.preset_name} recognises {100 * rate:.0f} %"
                        if probe and rate is not None
                        else ""
                    )
                    + f" (frames {rendered_s:.1f} s)"
                )
            baseline_only = (
                scene == "flat"
                and condition == "reference"
                and (years not in config.epochs or "reference" not in config.conditions)
            )
            if baseline_only:
                continue
            for m in matchers:
                baseline = median(inliers[(m.name, "flat", "reference", 0)])
                value = median(inliers[(m.name, scene, condition, years)])
                yield RealismRow(
                    m.name,
                    "synthetic",
                    condition,
                    years,
                    ratio_to(value, baseline),
                    value,
                    config.frames,
                    baseline,
                    scene=scene,
                    recognition_rate=rate,
                )
    finally:
        if renderer is not None and hasattr(renderer, "close"):
            renderer.close()


def _candidates(grid: Any, landmark: Any) -> tuple[str, ...]:
    """The landmark and its 4 neighbours, as the navigator asks over a landmark."""
    return (landmark.id, *(other.id for other in grid.neighbours(landmark).values()))


def _world_probe(
    world: Any,
    config: RealismConfig,
    landmarks: Sequence[Any],
    tile_of: Callable[[Any], NDArray[np.uint8]],
    footprint: tuple[float, float],
    tile_px: tuple[int, int],
) -> RecognitionProbe | None:
    """The recognition probe over the benchmark's tiles of the frames' landmarks and their neighbours."""
    preset_name = config.recogniser_preset
    if preset_name is None:
        return None
    grid = world.grid
    needed = {c for lm in landmarks for c in _candidates(grid, lm)}
    by_id = {lm.id: lm for lm in grid.landmarks if lm.id in needed}
    return RecognitionProbe(
        preset_name,
        lambda landmark_id: np.asarray(tile_of(by_id[landmark_id])),
        sorted(by_id),
        gsd_m=footprint[0] / tile_px[0],
        centers_enu_m={i: lm.center_enu_m for i, lm in by_id.items()},
        cell_half_extent_m=(grid.spacing_east_m / 2.0, grid.spacing_north_m / 2.0),
    )


def real_rows(
    paths: Sequence[str | Path],
    config: RealismConfig,
    *,
    years: Sequence[int] | None = None,
    tile_px: tuple[int, int] = (640, 480),
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
) -> list[RealismRow]:
    """Rows of every matcher x (reference date, flight date) pairing of co-registered mosaics."""
    return list(
        iter_real_rows(paths, config, years=years, tile_px=tile_px, progress=progress, metadata=metadata)
    )


def iter_real_rows(
    paths: Sequence[str | Path],
    config: RealismConfig,
    *,
    years: Sequence[int] | None = None,
    tile_px: tuple[int, int] = (640, 480),
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> Iterator[RealismRow]:
    """:func:`real_rows`, each pairing's row as soon as it is measured; ends early once ``stop`` is set."""
    if len(paths) < 2:
        raise ConfigError(f"--real needs a reference and at least one other date, got {len(paths)} file(s)")
    if years is None:
        years = [year_from_name(p) for p in paths]
    if len(years) != len(paths):
        raise ConfigError(f"--years gives {len(years)} years for {len(paths)} --real files")
    names = [Path(p).name for p in paths]
    if len(set(names)) != len(names):
        raise ConfigError(f"--real names a file twice: {names}")
    mosaics = load_coregistered(paths[0], paths[1:])
    reference = mosaics[0]
    gsd = reference.gsd_m
    footprint = (tile_px[0] * gsd, tile_px[1] * gsd)
    e0, n0, e1, n1 = common_area_enu_m(mosaics)
    reach_e, reach_n = pose_reach_m(footprint, config)
    centres_e = _lattice(e0 + reach_e, e1 - reach_e)
    centres_n = _lattice(n0 + reach_n, n1 - reach_n)
    if not centres_e or not centres_n:
        raise ConfigError(
            f"the common area of the --real mosaics ({e1 - e0:.0f} m x {n1 - n0:.0f} m) is smaller than one "
            f"jittered {tile_px[0]}x{tile_px[1]} px frame ({2 * reach_e:.0f} m x {2 * reach_n:.0f} m at "
            f"{gsd:g} m/px); use a smaller --tile-px or less jitter"
        )
    centres = [(e, n) for n in centres_n for e in centres_e]
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 14]))
    poses = draw_poses(centres, config.real_frames, footprint, config, rng)
    if config.all_pairs:
        pairs = [(i, j) for i, j in itertools.permutations(range(len(paths)), 2)]
    else:
        pairs = [(0, j) for j in range(1, len(paths))]
    refs = sorted({i for i, _ in pairs})
    flights = sorted({j for _, j in pairs} | set(refs))
    matchers = [Matcher(name) for name in config.matchers]
    meta = metadata if metadata is not None else {}
    meta.setdefault("chance_inliers", {})
    meta["real"] = {
        "files": [str(p) for p in paths],
        "years": list(years),
        "gsd_m": gsd,
        "tile_px": list(tile_px),
        "tile_footprint_m": list(footprint),
        "tile_centres": len(centres),
        "pairs": [[names[i], names[j]] for i, j in pairs],
    }
    rates = _real_recognition(mosaics, centres, poses, pairs, footprint, tile_px, config, stop)
    for m in matchers:
        if _stopped(stop):
            return
        tiles = {
            i: [m.extract(mosaics[i].view(e, n, footprint_m=footprint, size_px=tile_px)) for e, n in centres]
            for i in refs
        }
        frames = {j: [frame_of(mosaics[j], pose, footprint, tile_px) for pose in poses] for j in flights}
        features = {j: [m.extract(f) for f in frames[j]] for j in flights}

        def tile_for(i: int, k: int, tiles: dict[int, list[Features]] = tiles) -> Features:
            return tiles[i][k % len(centres)]

        baselines = {
            i: median([m.inliers(features[i][k], tile_for(i, k)) for k in range(len(poses))]) for i in refs
        }
        meta["chance_inliers"][f"real:{m.name}"] = chance_inliers(
            m, [tile_for(refs[0], k) for k in range(len(poses))], frames[refs[0]]
        )
        for i, j in pairs:
            if _stopped(stop):
                return
            value = median([m.inliers(features[j][k], tile_for(i, k)) for k in range(len(poses))])
            row = RealismRow(
                m.name,
                "real",
                "reference",
                abs(int(years[j]) - int(years[i])),
                ratio_to(value, baselines[i]),
                value,
                len(poses),
                baselines[i],
                reference=names[i],
                flight=names[j],
                recognition_rate=rates.get((i, j)),
            )
            if progress is not None:
                progress(
                    f"real {m.name}: {names[i]} -> {names[j]} ({row.gap_years} y): ratio {row.ratio:.3f}"
                )
            yield row


def _real_recognition(
    mosaics: Sequence[Mosaic],
    centres: Sequence[tuple[float, float]],
    poses: Sequence[Pose],
    pairs: Sequence[tuple[int, int]],
    footprint: tuple[float, float],
    tile_px: tuple[int, int],
    config: RealismConfig,
    stop: threading.Event | None,
) -> dict[tuple[int, int], float]:
    """Per (reference date, flight date): the preset's recognition rate, every lattice tile a candidate."""
    preset_name = config.recogniser_preset
    if preset_name is None:
        return {}
    ids = [f"t{k}" for k in range(len(centres))]
    spacing = [abs(b - a) for a, b in itertools.pairwise(sorted({e for e, _ in centres}))] or [footprint[0]]
    rates: dict[tuple[int, int], float] = {}
    probes: dict[int, RecognitionProbe] = {}
    for i, j in pairs:
        if _stopped(stop):
            break
        if i not in probes:
            reference = mosaics[i]
            probes[i] = RecognitionProbe(
                preset_name,
                functools.partial(_lattice_tile, reference, centres, footprint, tile_px),
                ids,
                gsd_m=footprint[0] / tile_px[0],
                centers_enu_m=dict(zip(ids, centres, strict=True)),
                cell_half_extent_m=(min(spacing) / 2.0, min(spacing) / 2.0),
            )
        frames = [
            RecognitionFrame(
                np.ascontiguousarray(frame_of(mosaics[j], pose, footprint, tile_px)[..., ::-1]),
                ids[k % len(centres)],
                tuple(ids),
                pose.heading_ned_rad,
                footprint[0] * pose.scale / tile_px[0],
            )
            for k, pose in enumerate(poses)
        ]
        rates[(i, j)] = probes[i].rate(frames)
    return rates


def _lattice_tile(
    reference: Mosaic,
    centres: Sequence[tuple[float, float]],
    footprint_m: tuple[float, float],
    tile_px: tuple[int, int],
    landmark_id: str,
) -> NDArray[np.uint8]:
    """The reference's tile of lattice point ``t<k>``."""
    east_m, north_m = centres[int(landmark_id[1:])]
    return reference.view(east_m, north_m, footprint_m=footprint_m, size_px=tile_px)


def _stopped(stop: threading.Event | None) -> bool:
    return stop is not None and stop.is_set()


def _lattice(low: float, high: float, count: int = 3) -> list[float]:
    if high < low:
        return []
    if high - low < 1e-6:
        return [low]
    return [float(v) for v in np.linspace(low, high, count)]
