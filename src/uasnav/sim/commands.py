"""`uasnav` subcommands contributed by `uasnav.sim` (thin: parse, call the library)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uasnav import ports
from uasnav.cli import number_argument
from uasnav.errors import ConfigError

if TYPE_CHECKING:
    from uasnav.signals import StopEvent
    from uasnav.sim.home import Home
    from uasnav.world.folder import World


_speed = number_argument("--speed must be a number > 0 (or 'inf' for unpaced)", lambda value: value > 0)
_duration = number_argument("--duration must be simulated seconds >= 0 (or 'inf')", lambda value: value >= 0)


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer 0..65535, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be 0..65535, got {value}")
    return value


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add this subpackage's subcommands to the `uasnav` parser."""
    parser = subparsers.add_parser(
        "sim",
        help="run the SITL simulator headless (PX4-compatible MAVLink + camera stream)",
        description=(
            "Run the simulated quadrotor with a PX4-like autopilot. MAVSDK connects with "
            f"udpin://0.0.0.0:{ports.API_CLIENT_PORT} (vehicle sends from {ports.API_VEHICLE_PORT}), "
            f"ground stations listen on {ports.GCS_CLIENT_PORT} (vehicle sends from "
            f"{ports.GCS_VEHICLE_PORT}). Stops cleanly on Ctrl-C or SIGTERM."
        ),
    )
    parser.add_argument(
        "--world", default=None, help="world folder or preset name (omit: bare ground, no camera)"
    )
    parser.add_argument(
        "--condition", default=None, help="flight condition of the world (default: its reference)"
    )
    parser.add_argument(
        "--speed", type=_speed, default=1.0, help="real-time factor (default 1; 'inf' unpaced)"
    )
    parser.add_argument(
        "--gps", choices=("on", "off"), default="on", help="off: GPS-denied (no position leaves)"
    )
    parser.add_argument(
        "--renderer",
        choices=("auto", "egl", "tiny", "warp"),
        default="auto",
        help=(
            "camera renderer: egl (PyBullet EGL, GPU or Mesa), tiny (TinyRenderer), warp (exact "
            "homography of the flat ground, fastest), auto (egl if it works and no other EGL "
            "scene is open in this process, else tiny)"
        ),
    )
    parser.add_argument(
        "--scene",
        choices=("auto", "flat", "3d"),
        default="auto",
        help="flat: the ground mosaic; 3d: houses, trees and cars as geometry (egl/tiny; warp draws flat "
        "only); auto: 3d for a procedural world unless --renderer warp, flat for imagery",
    )
    parser.add_argument("--airframe", default="x500", help="airframe preset (x500, cf2x)")
    parser.add_argument(
        "--signing-key", default=None, metavar="FILE", help="MAVLink 2 signing key (32 bytes or 64 hex)"
    )
    add_link_arguments(parser)
    parser.add_argument(
        "--gcs-port",
        type=_port,
        default=ports.GCS_CLIENT_PORT,
        help=f"ground-station port ({ports.GCS_CLIENT_PORT})",
    )
    parser.add_argument(
        "--gcs-local-port",
        type=_port,
        default=ports.GCS_VEHICLE_PORT,
        help=f"vehicle's GCS-link port ({ports.GCS_VEHICLE_PORT})",
    )
    parser.add_argument("--no-camera", action="store_true", help="do not render or stream the camera")
    parser.add_argument(
        "--camera-rate",
        type=float,
        default=20.0,
        metavar="HZ",
        help="camera frames per simulated second (20)",
    )
    parser.add_argument(
        "--start",
        default=None,
        metavar="LANDMARK|E,N",
        help="where the vehicle starts: a landmark id of the world (e.g. r9c0) or east,north metres (ENU)",
    )
    parser.add_argument(
        "--home",
        default=None,
        metavar="LAT,LON[,ALT]",
        help=(
            "the vehicle's home, as PX4 SITL's PX4_HOME_LAT/PX4_HOME_LON/PX4_HOME_ALT (which are read "
            "too; this wins): degrees and metres AMSL. A procedural world (or none) moves there; a "
            "world built from real imagery stays put and the home must lie over it"
        ),
    )
    parser.add_argument(
        "--heading", type=float, default=0.0, metavar="DEG", help="initial compass heading (0 = north)"
    )
    parser.add_argument(
        "--log-dir", default=None, metavar="DIR", help="write flight.tlog and ground_truth.csv here"
    )
    parser.add_argument(
        "--duration", type=_duration, default=None, metavar="S", help="stop after S simulated seconds"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--telemetry-noise",
        action="store_true",
        help="add seeded estimator-like noise to reported position, velocity and attitude",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="PX4 parameter override (repeatable)",
    )
    parser.set_defaults(handler=_run_sim)


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """The vehicle's addresses and ports (``uasnav sim`` and ``python -m uasnav.missions.sim_process``)."""
    parser.add_argument(
        "--bind", default=ports.LOOPBACK, help=f"address the vehicle binds (default {ports.LOOPBACK})"
    )
    parser.add_argument(
        "--remote",
        default=ports.LOOPBACK,
        help=f"address the vehicle sends to first, where MAVSDK listens (default {ports.LOOPBACK})",
    )
    parser.add_argument(
        "--api-port",
        type=_port,
        default=ports.API_CLIENT_PORT,
        help=f"MAVSDK port the vehicle sends to ({ports.API_CLIENT_PORT})",
    )
    parser.add_argument(
        "--api-local-port",
        type=_port,
        default=ports.API_VEHICLE_PORT,
        help=f"vehicle's API-link port ({ports.API_VEHICLE_PORT}; 0: any free)",
    )
    parser.add_argument(
        "--stream-port",
        type=_port,
        default=ports.CAMERA_STREAM_PORT,
        help=f"camera MJPEG HTTP port ({ports.CAMERA_STREAM_PORT}; 0: any free)",
    )


def _parse_params(items: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--param {item!r} must look like NAME=VALUE, e.g. MIS_TAKEOFF_ALT=60")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ConfigError(f"--param {item!r}: value {value!r} is not a number") from None
    return out


def _start_position(text: str | None, world: Any) -> tuple[float, float, float]:
    """ENU start position from ``--start``: a landmark id of the (loaded) world, or ``east,north`` metres.

    East, north must lie over the world's ground (its mosaic), or without a world within
    ``MAX_TARGET_DISTANCE_M`` of the origin (where the commander still accepts targets).
    """
    from uasnav.sim.global_targets import MAX_TARGET_DISTANCE_M

    if text is None:
        return (0.0, 0.0, 0.0)
    parts = text.split(",")
    if len(parts) == 2:
        try:
            east, north = float(parts[0]), float(parts[1])
        except ValueError:
            raise ConfigError(
                f"--start {text!r}: east,north must be two numbers in metres, e.g. 20,-15"
            ) from None
        if world is not None:
            e0, n0, e1, n1 = world.manifest.mosaic_bounds_enu_m
            if not (e0 <= east <= e1 and n0 <= north <= n1):
                raise ConfigError(
                    f"--start {text!r} is outside world {world.name!r}: east {e0:.0f}..{e1:.0f} m, "
                    f"north {n0:.0f}..{n1:.0f} m"
                )
        elif (
            not (math.isfinite(east) and math.isfinite(north))
            or math.hypot(east, north) > MAX_TARGET_DISTANCE_M
        ):
            raise ConfigError(
                f"--start {text!r} must be finite and within {MAX_TARGET_DISTANCE_M / 1000:.0f} km of the origin"
            )
        return (east, north, 0.0)
    if world is None:
        raise ConfigError(
            f"--start {text!r} names a landmark, which needs --world; or give east,north metres"
        )
    landmark = world.grid.landmark(text)
    return (landmark.center_east_m, landmark.center_north_m, 0.0)


def _run_sim(args: argparse.Namespace) -> int:
    from uasnav.signals import stop_on_signals
    from uasnav.sim.home import home_from_environment, parse_home
    from uasnav.sim.px4_params import ParamStore, param_spec

    if args.signing_key is not None:
        from uasnav.sim.mavlink_link import read_signing_key

        read_signing_key(args.signing_key)  # a bad key file fails here, before anything starts
    params = _parse_params(args.param)
    for name in params:
        param_spec(name)  # unknown names fail here, with the valid ones listed
    ParamStore(params)  # and values out of PX4's range
    if args.condition is not None and args.world is None:
        raise ConfigError(
            f"--condition {args.condition!r} needs --world: without a world there is no ground to change"
        )
    if args.condition is not None and not Path(args.world).expanduser().is_dir():
        from uasnav.perturbation import condition

        # A preset world has the presets (and their epochs) only: refuse before building it.
        condition(args.condition)
    if not math.isfinite(args.heading):
        raise ConfigError(f"--heading must be a finite compass heading in degrees, got {args.heading}")
    from uasnav.sim.world_scene import check_scene

    check_scene(args.scene, args.renderer)  # warp + 3d: one line, not a validation traceback
    home = parse_home(args.home) if args.home is not None else home_from_environment()
    # A signal while starting (building a world on first use, a 3D scene) unwinds at once, as
    # Ctrl-C would; the builder's pool is terminated on the way out (uasnav.signals). Once the
    # simulator runs, a signal stops its loop and the results are kept.
    with stop_on_signals(interrupt_while_starting=True) as stop:
        world = world_dir = None
        if args.world is not None:
            # Resolved (and, for a preset, built) once: the simulator gets the loaded world.
            from uasnav.world.cache import resolve_world
            from uasnav.world.folder import load_world

            world_dir = resolve_world(args.world, progress=True)
            world = load_world(world_dir)
            world.resolve_condition(args.condition)  # an unknown condition fails before the simulator starts
        start_enu_m = _start_position(args.start, world)
        return _serve(args, params, home, start_enu_m, world_dir, world, stop)


def _serve(
    args: argparse.Namespace,
    params: dict[str, float],
    home: Home | None,
    start_enu_m: tuple[float, float, float] | None,
    world_dir: Path | None,
    world: World | None,
    stop: StopEvent,
) -> int:
    """Run the simulator until ``--duration`` or a stop signal."""
    from uasnav.sim.mavlink_endpoint import MavlinkConfig
    from uasnav.sim.sensor_noise import TelemetryNoise
    from uasnav.sim.simulator import SimConfig, Simulator

    config = SimConfig(
        world=None if world_dir is None else str(world_dir),
        condition=args.condition,
        airframe=args.airframe,
        speed_factor=args.speed,
        gps=args.gps == "on",
        renderer=args.renderer,
        scene=args.scene,
        camera=not args.no_camera,
        camera_rate_hz=args.camera_rate,
        start_position_enu_m=start_enu_m,
        home_latitude_deg=home.latitude_deg if home is not None else None,
        home_longitude_deg=home.longitude_deg if home is not None else None,
        home_altitude_m=home.altitude_m if home is not None else None,
        start_heading_deg=args.heading,
        stream_port=None if args.no_camera else args.stream_port,
        mavlink=MavlinkConfig(
            bind_host=args.bind,
            remote_host=args.remote,
            api_local_port=args.api_local_port,
            api_remote_port=args.api_port,
            gcs_local_port=args.gcs_local_port,
            gcs_remote_port=args.gcs_port,
        ),
        signing_key_file=args.signing_key,
        log_dir=args.log_dir,
        seed=args.seed,
        params=params,
        telemetry_noise=TelemetryNoise() if args.telemetry_noise else None,
    )
    with Simulator(config, world=world) as sim:
        stop.started()
        east, north, _ = sim.state.position_enu_m
        lat, lon, alt = sim.georef.geodetic_from_enu_point(east, north, 0.0)  # the ground there
        print(
            f"uasnav sim: {config.airframe} at home {lat:.6f}, {lon:.6f}, {alt:.1f} m AMSL"
            f"; gps {'on' if config.gps else 'off'}; speed x{config.speed_factor:g}"
            f"; renderer {sim.scene.renderer if sim.camera is not None else 'none'}"
            + (f"; scene {sim.prepared_scene.kind}" if sim.prepared_scene is not None else "")
        )
        urls = sim.urls()
        for name, url in urls.items():
            print(f"  {name:14s} {url}")
        if "mavsdk" in urls:
            print(f'  MAVSDK:   Mavsdk(...).add_any_connection("{urls["mavsdk"]}")')
        if "gcs" in urls:
            print(f"  MAVProxy: mavproxy.py --master={urls['gcs']}   (QGroundControl: UDP {args.gcs_port})")
        if "camera_stream" in urls:
            print(f'  OpenCV:   cv2.VideoCapture("{urls["camera_stream"]}")')
        if sim.tlog is not None:
            print(f"  {'logs':14s} {sim.tlog.path.parent}")
        print("Ctrl-C to stop.", flush=True)
        duration = args.duration if args.duration is None or math.isfinite(args.duration) else None
        if not stop.is_set():
            sim.run(duration, stop=stop)
        stats = sim.endpoint.stats if sim.endpoint is not None else None
    if stats is not None:
        print(
            f"uasnav sim: stopped at t={sim.time_s:.1f} s; {stats.commands_handled} commands, "
            f"{stats.rejected_signature} unsigned/badly signed packets dropped",
            flush=True,
        )
    sys.stdout.flush()
    return 0
