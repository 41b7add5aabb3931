"""Downward-camera frames per second for each renderer, and what image effects and JPEG add.

Prints, per renderer (egl, tiny, warp), the render time of a 640x480 frame over a textured
400 m x 300 m ground (the paper's block plus a margin; 0.1 m/px mosaic baked at the camera's
0.15 m/px), then the cost of a few image-effect presets and of the MJPEG stream's JPEG encode.
The poses follow a flight across the block (moving, yawing, tilting) so no frame is a repeat.

    python benchmarks/camera_fps.py [--frames 40] [--renderers egl,tiny,warp] [--threads 1]

:func:`measure_camera_fps` is the library-style entry point ``benchmarks/sim_speed.py`` uses.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from dataclasses import dataclass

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


def measure_effects_ms(frames: int = 20) -> dict[str, tuple[float, float]]:
    """(wall, CPU) ms of the image effects of a few presets on a 640x480 frame, with motion blur."""
    texture = synthetic_block()
    camera = DownwardCamera(pybullet_scene.connect("warp"), ground=texture)
    image = np.ascontiguousarray(camera.render_rgb(flight_states(1)[0])[:, :, ::-1])
    motion = ImageMotion(2.5, 0.8, 0.002, (319.5, 239.5))
    rng = np.random.default_rng(0)
    out = {}
    for name in ("summer-noon-clear", "summer-noon-haze", "autumn-noon-wet", "summer-noon-sensor"):
        effects = CONDITIONS[name].image
        apply_image_effects(image, effects, rng, motion=motion)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(frames):
            apply_image_effects(image, effects, rng, motion=motion)
        out[name] = ((time.perf_counter() - t0) / frames * 1e3, (time.process_time() - c0) / frames * 1e3)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(frames):
        cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
    out["jpeg-encode-q90 (stream)"] = (
        (time.perf_counter() - t0) / frames * 1e3,
        (time.process_time() - c0) / frames * 1e3,
    )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--renderers", default="egl,tiny,warp")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (the sim renders on one core)")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    print(f"camera 640x480, hfov {CameraConfig().hfov_deg:.2f} deg, {args.frames} frames per renderer")
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (wall times grow with it; CPU ms do not)"
    )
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
    print("image effects per 640x480 frame (with motion blur): wall ms, CPU ms")
    for name, (wall_ms, cpu_ms) in measure_effects_ms().items():
        print(f"  {name:28s} {wall_ms:6.1f} {cpu_ms:6.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
