"""Downward-camera frames per second for each renderer, flat and 3D, and what image effects add.

Prints, in one run (so that ratios compare like with like on a shared machine):

1. per renderer (egl, tiny, warp), the render time of a 640x480 frame over a textured
   400 m x 300 m synthetic ground (0.1 m/px mosaic baked at the camera's 0.15 m/px);
2. with ``--world`` (default: the residential-block preset, built once into the user cache):
   flat against 3D scene per renderer over the real block — build time of the 3D scene
   (uncached), triangle and body counts, frame time, and frame time *with the condition's image
   effects* (the issue-14 aim: <= 50 ms with EGL on 2 idle cores); ratios 3D / flat;
3. the image effects of every distinct condition per 640x480 frame, before (the stage-by-stage
   reference) and after (the frame-rate path), with 1 and 2 OpenCV threads (aim: <= 8 ms);
4. the MJPEG stream's JPEG encode.

The poses follow a flight across the block (moving, yawing, tilting) so no frame is a repeat.

    python benchmarks/camera_fps.py [--frames 40] [--renderers egl,tiny,warp] [--threads 1]
                                    [--world residential-block] [--condition summer-noon-clear]
                                    [--crown mesh|cap|both] [--skip-synthetic] [--skip-world]

The lead's idle-machine re-measure of the issue-14 aims is ``make bench-camera`` (this script
with its defaults). :func:`measure_camera_fps` is the entry point ``benchmarks/sim_speed.py`` uses.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from uasnav.errors import SimError
from uasnav.frames import quat_wxyz_from_euler_rpy
from uasnav.image_effects import ImageMotion, apply_image_effects
from uasnav.perturbation import CONDITIONS
from uasnav.sim import pybullet_scene
from uasnav.sim.camera import DEFAULT_ALTITUDE_M, CameraConfig, DownwardCamera
from uasnav.sim.ground_mesh import GroundTexture, bake_ground_mesh
from uasnav.sim.state import VehicleState


@dataclass(frozen=True)
class FpsResult:
    renderer: str
    frames: int
    mean_ms: float
    median_ms: float
    p90_ms: float
    first_frame_ms: float
    setup_s: float
    cpu_ms: float  # process CPU time per frame (all threads): robust to other load on the machine

    @property
    def fps(self) -> float:
        return 1000.0 / self.mean_ms


def synthetic_block(seed: int = 0, *, width_m: float = 400.0, height_m: float = 300.0) -> GroundTexture:
    """A residential-looking synthetic mosaic at 0.1 m/px: smooth colour fields plus 'houses'."""
    rng = np.random.default_rng(seed)
    gsd = 0.1
    width, height = round(width_m / gsd), round(height_m / gsd)
    coarse = rng.integers(40, 200, (height // 50, width // 50, 3)).astype(np.uint8)
    image = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    for _ in range(400):
        x, y = int(rng.integers(0, width - 120)), int(rng.integers(0, height - 120))
        w, h = int(rng.integers(60, 120)), int(rng.integers(60, 120))
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        cv2.rectangle(image, (x, y), (x + w, y + h), colour, -1)
    return GroundTexture(np.ascontiguousarray(image), gsd, -width_m / 2, height_m / 2)


def flight_states(frames: int, *, altitude_m: float = DEFAULT_ALTITUDE_M) -> list[VehicleState]:
    """A pass across the block: 8 m/s east, a slow yaw, a little roll and pitch; 20 Hz frames."""
    states = []
    for i in range(frames):
        t = i / 20.0
        q = quat_wxyz_from_euler_rpy(0.05 * math.sin(t), 0.04 * math.cos(0.7 * t), math.pi / 2 + 0.1 * t)
        states.append(
            VehicleState(
                time_s=t,
                position_enu_m=(-120.0 + 8.0 * t, 10.0 * math.sin(0.3 * t), altitude_m),
                velocity_enu_m_s=(8.0, 3.0 * math.cos(0.3 * t), 0.0),
                quat_enu_flu_wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                angular_velocity_flu_rad_s=(0.05 * math.cos(t), -0.03 * math.sin(0.7 * t), 0.1),
                on_ground=False,
            )
        )
    return states


def measure_camera_fps(
    renderer: str,
    *,
    frames: int = 40,
    texture: GroundTexture | None = None,
    config: CameraConfig | None = None,
) -> FpsResult:
    """Render ``frames`` clean frames with ``renderer`` (no effects) and time them.

    Raises :class:`SimError` when the renderer is unavailable (e.g. EGL without a display).
    """
    texture = texture if texture is not None else synthetic_block()
    config = config if config is not None else CameraConfig()
    started = time.perf_counter()
    scene = pybullet_scene.connect(renderer)
    try:
        camera_gsd = config.intrinsics.gsd_m(DEFAULT_ALTITUDE_M)
        mesh = bake_ground_mesh(texture, texture_gsd_m=max(texture.gsd_m, camera_gsd))
        pybullet_scene.load_ground(scene, mesh)
        camera = DownwardCamera(scene, config, ground=texture)
        setup_s = time.perf_counter() - started
        states = flight_states(frames + 1)
        t0 = time.perf_counter()
        camera.render_rgb(states[0])
        first_ms = (time.perf_counter() - t0) * 1e3
        times_ms = []
        cpu0 = time.process_time()
        for state in states[1:]:
            t0 = time.perf_counter()
            camera.render_rgb(state)
            times_ms.append((time.perf_counter() - t0) * 1e3)
        cpu_ms = (time.process_time() - cpu0) / frames * 1e3
    finally:
        pybullet_scene.disconnect(scene)
    times_ms.sort()
    return FpsResult(
        renderer=scene.renderer,
        frames=frames,
        mean_ms=statistics.fmean(times_ms),
        median_ms=statistics.median(times_ms),
        p90_ms=times_ms[int(0.9 * (len(times_ms) - 1))],
        first_frame_ms=first_ms,
        setup_s=setup_s,
        cpu_ms=cpu_ms,
    )


def distinct_effects() -> dict[str, Any]:
    """One condition name per distinct set of image effects (conditions share them: clear, haze, ...)."""
    seen: dict[str, Any] = {}
    keys: set[str] = set()
    for name, condition in CONDITIONS.items():
        key = condition.image.model_dump_json()
        if key not in keys:
            keys.add(key)
            seen[name] = condition.image
    return seen


def _time_ms(function: Any, frames: int) -> tuple[float, float, float]:
    """(median wall ms, min wall ms, CPU ms) of ``frames`` calls after one warm-up call."""
    function()
    times = []
    cpu0 = time.process_time()
    for _ in range(frames):
        t0 = time.perf_counter()
        function()
        times.append((time.perf_counter() - t0) * 1e3)
    cpu_ms = (time.process_time() - cpu0) / frames * 1e3
    return statistics.median(times), min(times), cpu_ms


def measure_effects_ms(
    frames: int = 20, *, threads: int = 1
) -> dict[str, dict[str, tuple[float, float, float]]]:
    """Per distinct condition: ``{"before": (median, min, cpu) ms, "after": ...}`` on a 640x480 frame with motion blur."""
    from uasnav.image_effects.reference import apply_image_effects_reference

    previous = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        texture = synthetic_block()
        camera = DownwardCamera(pybullet_scene.connect("warp"), ground=texture)
        image = np.ascontiguousarray(camera.render_rgb(flight_states(1)[0])[:, :, ::-1])
        motion = ImageMotion(2.5, 0.8, 0.002, (319.5, 239.5))
        rng = np.random.default_rng(0)
        out: dict[str, dict[str, tuple[float, float, float]]] = {}
        for name, effects in distinct_effects().items():
            out[name] = {
                "before": _time_ms(
                    lambda e=effects: apply_image_effects_reference(image, e, rng, motion=motion), frames
                ),
                "after": _time_ms(
                    lambda e=effects: apply_image_effects(image, e, rng, motion=motion), frames
                ),
            }
        out["jpeg-encode-q90 (stream)"] = {
            "after": _time_ms(lambda: cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90]), frames)
        }
        return out
    finally:
        cv2.setNumThreads(previous)


@dataclass(frozen=True)
class SceneResult:
    renderer: str
    scene: str
    crown: str
    build_s: float  # the 3D scene, uncached (0 for flat: a ground bake only)
    setup_s: float  # connect + load bodies (+ the first frame's texture upload)
    triangles: int
    bodies: int
    render_ms: tuple[float, float, float]  # median, min, CPU
    with_effects_ms: tuple[float, float, float]


def block_states(frames: int, *, altitude_m: float = DEFAULT_ALTITUDE_M) -> list[VehicleState]:
    """A pass over the residential block's landmarks: 8 m/s, slow yaw, small tilts (20 Hz frames)."""
    states = []
    for i in range(frames):
        t = i / 20.0
        q = quat_wxyz_from_euler_rpy(0.04 * math.sin(t), 0.03 * math.cos(0.7 * t), math.pi / 2 + 0.2 * t)
        east = -150.0 + (8.0 * t * 4) % 300.0  # 4 x faster than flight: more of the block per run
        states.append(
            VehicleState(
                time_s=t,
                position_enu_m=(east, 30.0 * math.sin(0.2 * t), altitude_m),
                velocity_enu_m_s=(8.0, 0.0, 0.0),
                quat_enu_flu_wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                angular_velocity_flu_rad_s=(0.03 * math.cos(t), -0.02 * math.sin(0.7 * t), 0.1),
                on_ground=False,
            )
        )
    return states


def measure_scene(
    world: Any,
    condition: str,
    renderer: str,
    scene: str,
    *,
    frames: int,
    crown: str = "mesh",
    composite: bool = True,
) -> SceneResult:
    """Flat or 3D scene of ``world`` with ``renderer``: build, setup, frame time with and without effects.

    ``composite`` (3D): the camera warps the ground and rasterises only the objects over it (the
    default); False: the renderer draws the ground meshes too (the renderer before it).
    """
    import tempfile

    from uasnav.sim import world_scene
    from uasnav.world.procedural.meshes import MeshOptions

    with tempfile.TemporaryDirectory(prefix="uasnav-bench-scene-") as cache:
        t0 = time.perf_counter()
        pyscene = pybullet_scene.connect(renderer)
        try:
            t1 = time.perf_counter()
            prepared = world_scene.prepare_scene(
                world,
                condition,
                scene=scene,
                renderer=pyscene.renderer,
                mesh_options=MeshOptions(crown=crown),  # type: ignore[arg-type]
                cache_root=cache,
            )
            build_s = time.perf_counter() - t1 if scene == "3d" else 0.0
            t2 = time.perf_counter()
            by_warp = prepared.ground_by_warp and composite
            world_scene.load_scene(pyscene, prepared, ground_meshes=not by_warp)
            camera = DownwardCamera(
                pyscene,
                ground=prepared.ground_texture,
                effects=world.resolve_condition(condition).image,
                ground_by_warp=by_warp,
            )
            states = block_states(frames + 1)
            camera.render_rgb(states[0])
            setup_s = (t1 - t0) + (time.perf_counter() - t2)
            it = iter(states[1:] * 2)
            render = _time_ms(lambda: camera.render_rgb(next(it)), frames - 1)
            it2 = iter(states[1:] * 2)
            effects = _time_ms(lambda: camera.render(next(it2)), frames - 1)
        finally:
            pybullet_scene.disconnect(pyscene)
    bodies = (len(prepared.ground.tiles) if prepared.ground else 0) + (
        len(prepared.objects.tiles) if prepared.objects else 0
    )
    return SceneResult(
        pyscene.renderer,
        scene + ("" if scene == "flat" else "+warp" if by_warp else "+mesh"),
        crown if scene == "3d" else "-",
        build_s,
        setup_s,
        prepared.triangle_count,
        bodies,
        render,
        effects,
    )


def _load(text: str) -> str:
    return f"load average {os.getloadavg()[0]:.2f} ({text}) on {os.cpu_count()} CPUs"


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--renderers", default="egl,tiny,warp")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (the sim renders on one core)")
    parser.add_argument("--world", default="residential-block", help="world folder or preset for flat vs 3D")
    parser.add_argument("--condition", default="summer-noon-clear")
    parser.add_argument("--crown", default="mesh", choices=["mesh", "cap", "both"])
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--skip-world", action="store_true")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    print(f"camera 640x480, hfov {CameraConfig().hfov_deg:.2f} deg, {args.frames} frames per measurement")
    print(_load("at start; wall times grow with it, CPU ms much less"))
    if not args.skip_synthetic:
        print("\n1. synthetic textured ground (400 m x 300 m), clean frames")
        print(
            f"{'renderer':8s} {'fps':>7s} {'mean ms':>8s} {'median':>7s} {'p90':>7s} {'cpu ms':>7s} "
            f"{'first ms':>9s} {'setup s':>8s}"
        )
        for renderer in args.renderers.split(","):
            try:
                r = measure_camera_fps(renderer, frames=args.frames)
            except SimError as error:
                print(f"{renderer:8s} unavailable: {error}")
                continue
            print(
                f"{r.renderer:8s} {r.fps:7.1f} {r.mean_ms:8.1f} {r.median_ms:7.1f} {r.p90_ms:7.1f} {r.cpu_ms:7.1f} "
                f"{r.first_frame_ms:9.1f} {r.setup_s:8.2f}"
            )
    if not args.skip_world:
        from uasnav.world import load_world
        from uasnav.world.cache import resolve_world

        world = load_world(resolve_world(args.world))
        print(f"\n2. world {world.name} ({world.root}), condition {args.condition}: flat vs 3D scene")
        print(
            f"{'renderer':8s} {'scene':8s} {'crown':5s} {'build s':>8s} {'setup s':>8s} {'triangles':>10s} {'bodies':>6s} "
            f"{'render ms':>10s} {'(min)':>6s} {'(cpu)':>6s} {'+effects ms':>12s} {'(min)':>6s}"
        )
        crowns = ["mesh", "cap"] if args.crown == "both" else [args.crown]
        for renderer in [r for r in args.renderers.split(",") if r != "warp"]:
            flat: SceneResult | None = None
            # 3d+warp: objects rasterised over the warped ground (the camera's default); 3d+mesh:
            # the renderer draws the ground meshes too.
            cells = [("flat", "mesh", False)] + [("3d", c, comp) for c in crowns for comp in (True, False)]
            for scene, crown, composite in cells:
                try:
                    r = measure_scene(
                        world,
                        args.condition,
                        renderer,
                        scene,
                        frames=args.frames,
                        crown=crown,
                        composite=composite,
                    )
                except SimError as error:
                    print(f"{renderer:8s} {scene:5s} unavailable: {error}")
                    break
                flat = r if scene == "flat" else flat
                ratio = (
                    f"  x{r.render_ms[0] / flat.render_ms[0]:.2f} / x{r.with_effects_ms[0] / flat.with_effects_ms[0]:.2f} of flat"
                    if flat is not None and scene == "3d"
                    else ""
                )
                print(
                    f"{r.renderer:8s} {r.scene:8s} {r.crown:5s} {r.build_s:8.2f} {r.setup_s:8.2f} {r.triangles:10d} {r.bodies:6d} "
                    f"{r.render_ms[0]:10.1f} {r.render_ms[1]:6.1f} {r.render_ms[2]:6.1f} "
                    f"{r.with_effects_ms[0]:12.1f} {r.with_effects_ms[1]:6.1f}{ratio}"
                )
            print(f"  {_load('after ' + renderer)}")
    for threads in sorted({1, 2}):
        print(
            f"\n3. image effects per 640x480 frame with motion blur, {threads} OpenCV thread(s): median (min) wall ms, CPU ms"
        )
        print(
            f"  {'condition':28s} {'before':>16s} {'after':>16s} {'speed-up':>9s} {'cpu before':>11s} {'cpu after':>10s}"
        )
        for name, r in measure_effects_ms(threads=threads).items():
            before = r.get("before")
            after = r["after"]
            b = f"{before[0]:6.1f} ({before[1]:5.1f})" if before else " " * 14
            speedup = f"x{before[0] / after[0]:.1f}" if before else ""
            cpu_before = f"{before[2]:6.1f}" if before else ""
            print(
                f"  {name:28s} {b:>16s} {after[0]:6.1f} ({after[1]:5.1f})  {speedup:>7s} {cpu_before:>11s} {after[2]:10.1f}"
            )
        print(f"  {_load('after effects')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
