"""``uasnav locate`` speed and accuracy: seconds per photo, relocalising over the whole map.

Photos are rendered by the simulator's camera over a world (default: the residential block,
100 landmarks) at seeded random poses inside the grid: 60 m up, heading uniform, the mount
pitched to -90, -75 or -60 deg, and written as DJI-style JPEGs (EXIF 35 mm focal length, XMP
gimbal angles, relative altitude and GPS) of ``--photo-px`` (default 4000 x 3000, a 12 MP drone
photo: 2.4 cm/px at 60 m). They are then located exactly as ``uasnav locate`` does, from the
files (header, reduced JPEG decoding, rectification, retrieval and verification over every
landmark), with ``--threads`` for OpenCV/BLAS/torch.

Prints the time per photo (median, p90, max; wall and CPU: the machine is shared, and the CPU
time is what an idle machine would take at most), its parts (decode, rectify, recognise), the share
located within 5 m and the error percentiles, and, as the baseline measured in the same run, the
plain relocalisation of a nadir 640 x 480 frame (the navigator's own) per photo: the ratio says
what reading and rectifying a real photo costs on top.

    python benchmarks/locate.py [--world residential-block] [--photos 12] [--threads 2] [--scene flat|3d]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _render_photos(
    world, folder: Path, count: int, size: tuple[int, int], scene: str, seed: int
) -> list[tuple]:
    from PIL import Image

    from uasnav.sim.camera import CameraConfig
    from uasnav.sim.world_scene import SceneRenderer, nadir_state

    rng = np.random.default_rng(seed)
    grid = world.grid
    (west, east), (south, north) = (
        (grid.center_east_m - grid.extent_m[0] / 2, grid.center_east_m + grid.extent_m[0] / 2),
        (grid.center_north_m - grid.extent_m[1] / 2, grid.center_north_m + grid.extent_m[1] / 2),
    )
    # f35 = 24 mm on the larger side: hfov = 2 atan(18 / 24) = 73.7 deg.
    hfov_deg = math.degrees(2.0 * math.atan(18.0 / 24.0))
    truth = []
    by_pitch: dict[float, list[int]] = {}
    pitches = [float(rng.choice([-90.0, -75.0, -60.0])) for _ in range(count)]
    for i, pitch in enumerate(pitches):
        by_pitch.setdefault(pitch, []).append(i)
    poses = [
        (
            float(rng.uniform(west + 20, east - 20)),
            float(rng.uniform(south + 20, north - 20)),
            float(rng.uniform(-180, 180)),
        )
        for _ in range(count)
    ]
    renderer = "warp" if scene == "flat" else "auto"
    for pitch, indices in by_pitch.items():
        camera = CameraConfig(width_px=size[0], height_px=size[1], hfov_deg=hfov_deg, pitch_deg=pitch)
        with SceneRenderer(
            world, None, scene=scene, renderer=renderer, camera=camera, effects=False
        ) as views:
            for i in indices:
                e, n, heading = poses[i]
                image = views.render(
                    nadir_state(e, n, altitude_m=60.0, heading_ned_rad=math.radians(heading))
                ).image_bgr
                lat, lon, _ = world.georef.geodetic_from_enu_point(e, n, 0.0)
                xmp = (
                    '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
                    '<rdf:Description xmlns:drone-dji="http://www.dji.com/drone-dji/1.0/" '
                    f'drone-dji:GpsLatitude="{lat:+.9f}" drone-dji:GpsLongitude="{lon:+.9f}" '
                    f'drone-dji:RelativeAltitude="+60.00" drone-dji:GimbalRollDegree="+0.00" '
                    f'drone-dji:GimbalPitchDegree="{pitch:+.2f}" drone-dji:GimbalYawDegree="{heading:+.2f}"/>'
                    "</rdf:RDF></x:xmpmeta>"
                ).encode()
                exif = Image.Exif()
                exif.get_ifd(0x8769)[41989] = 24
                path = folder / f"photo_{i:03d}.jpg"
                Image.fromarray(image[:, :, ::-1]).save(path, quality=90, exif=exif, xmp=xmp)
                truth.append((path, e, n, pitch, heading))
    return sorted(truth)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--world", default="residential-block", help="world folder or preset (default: 100 landmarks)"
    )
    parser.add_argument("--photos", type=int, default=12)
    parser.add_argument("--photo-px", type=int, nargs=2, default=(4000, 3000), metavar=("W", "H"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--scene", choices=("flat", "3d"), default="flat")
    parser.add_argument("--preset", default="dense")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from uasnav.missions.recorded.locate import build_recognizer, locate_one
    from uasnav.missions.recorded.photo_cameras import photo_cameras
    from uasnav.vision.threads import set_threads
    from uasnav.world import load_world
    from uasnav.world.cache import resolve_world

    threads = set_threads(args.threads)
    world = load_world(resolve_world(args.world, progress=True))
    print(f"world {world.root.name}: {world.grid.size} landmarks; threads {threads}", flush=True)
    with tempfile.TemporaryDirectory(prefix="uasnav-locate-bench-") as tmp:
        folder = Path(tmp)
        started = time.perf_counter()
        truth = _render_photos(world, folder, args.photos, tuple(args.photo_px), args.scene, args.seed)
        print(
            f"rendered {len(truth)} photos of {args.photo_px[0]}x{args.photo_px[1]} px in {time.perf_counter() - started:.1f} s"
        )
        built = time.perf_counter()
        recognizer = build_recognizer(world, args.preset)
        build_s = time.perf_counter() - built
        cameras = photo_cameras([t[0] for t in truth], None, world.georef)
        # Warm-up (the retrieval index is built on first use), then the measured runs.
        locate_one(cameras[0], recognizer, world, None)
        rows = []
        for camera, (_, _e, _n, pitch, _heading) in zip(cameras, truth, strict=True):
            started, cpu = time.perf_counter(), time.process_time()
            result, outcome = locate_one(camera, recognizer, world, None)
            total = time.perf_counter() - started
            rows.append(
                (total, outcome.rectify_s, outcome.recognise_s, result, pitch, time.process_time() - cpu)
            )
        # Baseline: the navigator's plain relocalisation of a nadir 640 x 480 frame, per photo.
        from uasnav.vision.relocalise import Relocaliser

        stage = getattr(recognizer.recognizer, "stages", (recognizer.recognizer,))[0]
        relocaliser = Relocaliser(stage)
        mosaic = world.mosaic()
        baseline: list[float] = []
        baseline_cpu: list[float] = []
        for _, e, n, _, heading in truth:
            frame = mosaic.view(
                e, n, heading_ned_rad=math.radians(heading), footprint_m=(96.0, 72.0), size_px=(640, 480)
            )
            frame_bgr = np.ascontiguousarray(frame[:, :, ::-1])
            started, cpu = time.perf_counter(), time.process_time()
            relocaliser.relocalise(frame_bgr, heading_ned_rad=math.radians(heading), gsd_m=0.15)
            baseline.append(time.perf_counter() - started)
            baseline_cpu.append(time.process_time() - cpu)
    totals = np.array([r[0] for r in rows])
    decode = totals - np.array([r[1] + r[2] for r in rows])
    located = [r for r in rows if r[3].status == "located"]
    errors = np.array([r[3].error_m for r in located])
    right = int(np.sum(errors <= 5.0))
    print(f"recogniser built in {build_s:.1f} s")
    print(
        f"locate per photo: median {np.median(totals):.3f} s, p90 {np.percentile(totals, 90):.3f} s, max {totals.max():.3f} s "
        f"(decode+camera {np.median(decode):.3f} s, rectify {np.median([r[1] for r in rows]):.3f} s, "
        f"recognise {np.median([r[2] for r in rows]):.3f} s)"
    )
    cpu = np.array([r[5] for r in rows])
    print(
        f"  CPU time per photo (all threads): median {np.median(cpu):.3f} s; load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    print(
        f"baseline (nadir 640x480 relocalisation, same run): median {np.median(baseline):.3f} s "
        f"(CPU {np.median(baseline_cpu):.3f} s); locate / baseline {np.median(totals) / np.median(baseline):.2f}x "
        f"wall, {np.median(cpu) / np.median(baseline_cpu):.2f}x CPU"
    )
    print(f"located {len(located)}/{len(rows)}, within 5 m {right}/{len(rows)}", end="")
    if len(errors):
        print(
            f", error p50 {np.median(errors):.2f} m, p95 {np.percentile(errors, 95):.2f} m, max {errors.max():.2f} m"
        )
    else:
        print()
    for pitch in sorted({r[4] for r in rows}):
        mine = [r for r in rows if r[4] == pitch]
        ok = sum(1 for r in mine if r[3].status == "located" and r[3].error_m <= 5.0)
        print(
            f"  pitch {pitch:+.0f}: {ok}/{len(mine)} within 5 m, median {np.median([r[0] for r in mine]):.3f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
