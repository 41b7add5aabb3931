"""Simulator speed figures, in one run (prints them; asserts nothing).

1. Physics + autopilot real-time factor at 240 Hz without camera (lockstep, commander and
   cascaded controller in the loop, MAVLink endpoint off; then with the endpoint streaming).
2. Camera frames per second at 640x480 for each renderer available (egl, tiny, warp), over a
   textured ground, image effects of the reference condition.
3. MAVLink command round trip on 127.0.0.1 with the simulator running in real time:
   COMMAND_LONG -> COMMAND_ACK (pymavlink), and MAVSDK ``Param.set_param_float`` (answered by the PARAM_VALUE echo); median, p95.

    python benchmarks/sim_speed.py [--flight-s 60] [--frames 40] [--round-trips 200] [--paced-s 10]

``--paced-s S`` adds: ``--speed 1`` with the camera over a world, per renderer, for S wall
seconds (achieved speed factor, frame rate, frames dropped to keep pace).
"""

from __future__ import annotations

import argparse
import math
import socket
import statistics
import time

import numpy as np


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def physics_rtf(flight_s: float, *, with_endpoint: bool) -> float:
    from uasnav.sim.mavlink_endpoint import MavlinkConfig
    from uasnav.sim.simulator import SimConfig, Simulator

    mavlink = (
        MavlinkConfig(
            api_local_port=0, api_remote_port=_free_port(), gcs_local_port=0, gcs_remote_port=_free_port()
        )
        if with_endpoint
        else None
    )
    config = SimConfig(mavlink=mavlink, camera=False, params={"MIS_TAKEOFF_ALT": 10.0})
    with Simulator(config) as sim:
        sim.commander.arm()
        sim.commander.takeoff()
        start = time.perf_counter()
        sim.advance(flight_s / 2)
        lat, lon, _ = sim.georef.geodetic_from_enu((40.0, 30.0, 0.0))
        sim.commander.reposition(float(lat), float(lon), math.nan)
        sim.advance(flight_s / 2)
        wall = time.perf_counter() - start
    return flight_s / wall


def camera_fps(frames: int) -> dict[str, float]:
    from uasnav.sim import pybullet_scene
    from uasnav.sim.camera import CameraConfig, DownwardCamera
    from uasnav.sim.ground_mesh import GroundTexture, bake_ground_mesh
    from uasnav.sim.state import VehicleState

    rng = np.random.default_rng(0)
    # 400 m x 300 m of textured ground at 0.15 m/px (the camera's GSD at 60 m).
    coarse = rng.integers(0, 256, size=(200, 267, 3), dtype=np.uint8)
    import cv2

    image = cv2.resize(coarse, (2667, 2000), interpolation=cv2.INTER_CUBIC)
    texture = GroundTexture(np.ascontiguousarray(image), 0.15, -200.0, 150.0)
    mesh = bake_ground_mesh(texture)
    state = VehicleState(
        0.0, (0.0, 0.0, 60.0), (3.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), on_ground=False
    )
    results: dict[str, float] = {}
    for renderer in ("egl", "tiny", "warp"):
        try:
            scene = pybullet_scene.connect(renderer)
        except Exception as error:
            print(f"  camera {renderer:5s}: not available ({error})")
            continue
        try:
            pybullet_scene.load_ground(scene, mesh)
            camera = DownwardCamera(scene, CameraConfig(), ground=texture)
            camera.render(state)  # warm-up (texture upload)
            start = time.perf_counter()
            for i in range(frames):
                moved = VehicleState(
                    i * 0.05,
                    (i * 0.15, 0.0, 60.0),
                    (3.0, 0.0, 0.0),
                    (1.0, 0.0, 0.0, 0.0),
                    (0.0, 0.0, 0.0),
                    on_ground=False,
                )
                camera.render(moved)
            results[renderer] = frames / (time.perf_counter() - start)
        finally:
            pybullet_scene.disconnect(scene)
    return results


def round_trips(samples: int) -> dict[str, tuple[float, float]]:
    from pymavlink import mavutil

    from uasnav.sim.mavlink_endpoint import MavlinkConfig
    from uasnav.sim.simulator import SimConfig, Simulator

    api_port = _free_port()
    config = SimConfig(
        mavlink=MavlinkConfig(api_local_port=0, api_remote_port=api_port, gcs_enabled=False),
        camera=False,
        speed_factor=1.0,
    )
    out: dict[str, tuple[float, float]] = {}
    with Simulator(config).start():
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{api_port}", source_system=245, source_component=190
        )
        conn.wait_heartbeat(timeout=5)
        times = []
        for i in range(samples):
            start = time.perf_counter()
            # Alternate params so that no two consecutive commands look like retransmissions.
            conn.mav.command_long_send(1, 1, 512, 0, 148, i % 2, 0, 0, 0, 0, 0)
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                msg = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
                if msg is not None and msg.command == 512:
                    times.append(time.perf_counter() - start)
                    break
        conn.close()
        out["COMMAND_LONG->ACK (pymavlink)"] = _median_p95(times)
        from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe
        from mavsdk.plugins.param import Param

        log_subscribe(lambda level, msg, file, line: True)
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        m.add_any_connection(f"udpin://127.0.0.1:{api_port}")
        system = m.first_autopilot(timeout_s=10.0)
        param = Param(system)
        times = []
        # A set needs the vehicle's PARAM_VALUE echo (a get may be served from MAVSDK's cache).
        for i in range(max(10, samples // 4)):
            start = time.perf_counter()
            param.set_param_float("MIS_TAKEOFF_ALT", 2.5 + (i % 2))
            times.append(time.perf_counter() - start)
        out["MAVSDK set_param_float"] = _median_p95(times)
        param.destroy()
        m.destroy()
    return out


def paced_with_camera(world: str, renderer: str, wall_s: float) -> dict[str, float]:
    """``--speed 1`` with the camera in the loop: achieved speed and frame rate (one process
    per EGL scene, so call it once per renderer)."""
    from uasnav.sim.simulator import SimConfig, Simulator

    config = SimConfig(world=world, renderer=renderer, mavlink=None, speed_factor=1.0)  # type: ignore[arg-type]
    with Simulator(config) as sim:
        sim.start()
        start, sim0 = time.monotonic(), sim.time_s
        time.sleep(wall_s)
        wall = time.monotonic() - start
        sim_s, frames = sim.time_s - sim0, sim.frames_rendered
        sim.stop()
        return {"speed": sim_s / wall, "fps": frames / wall, "dropped": float(sim.frames_dropped)}


def _median_p95(times: list[float]) -> tuple[float, float]:
    if not times:
        return (math.nan, math.nan)
    ordered = sorted(times)
    return statistics.median(ordered) * 1e3, ordered[min(len(ordered) - 1, int(0.95 * len(ordered)))] * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flight-s", type=float, default=60.0)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--round-trips", type=int, default=200)
    parser.add_argument(
        "--paced-s",
        type=float,
        default=0.0,
        help="also run --speed 1 with the camera for this many wall seconds per renderer (0: skip)",
    )
    parser.add_argument("--world", default="residential-block", help="world for --paced-s")
    args = parser.parse_args()
    print("uasnav sim speed")
    rtf = physics_rtf(args.flight_s, with_endpoint=False)
    print(f"  physics + autopilot, 240 Hz, no camera, no MAVLink: {rtf:6.1f} x real time")
    rtf_link = physics_rtf(args.flight_s, with_endpoint=True)
    print(f"  physics + autopilot + MAVLink telemetry streams:   {rtf_link:6.1f} x real time")
    for renderer, fps in camera_fps(args.frames).items():
        print(f"  camera {renderer:5s} 640x480 with effects: {fps:6.1f} frames/s ({1e3 / fps:5.1f} ms/frame)")
    for name, (median_ms, p95_ms) in round_trips(args.round_trips).items():
        print(f"  round trip {name}: median {median_ms:6.2f} ms, p95 {p95_ms:6.2f} ms")
    if args.paced_s > 0:
        import subprocess
        import sys

        # One process per renderer: PyBullet allows one EGL scene per process.
        for renderer in ("egl", "tiny", "warp"):
            code = (
                "import sys; sys.path.insert(0, 'benchmarks'); import sim_speed as b; "
                f"r = b.paced_with_camera({args.world!r}, {renderer!r}, {args.paced_s}); "
                "print(f\"{r['speed']:.2f} {r['fps']:.1f} {r['dropped']:.0f}\")"
            )
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
            fields = out.stdout.strip().splitlines()[-1].split() if out.returncode == 0 else []
            if len(fields) != 3:
                print(f"  paced x1 + camera {renderer:5s}: failed ({out.stderr.strip().splitlines()[-1:]})")
                continue
            print(
                f"  paced x1 + camera {renderer:5s} ({args.world}): x{fields[0]} real time, "
                f"{fields[1]} frames/s, {fields[2]} frames dropped"
            )


if __name__ == "__main__":
    main()
