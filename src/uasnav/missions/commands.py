"""`uasnav` subcommands contributed by `uasnav.missions` (thin: parse, call the library).

* ``uasnav mission run NAME|FILE [--mode sitl|lockstep] [--set key=value ...] --out DIR``
* ``uasnav mission list`` — the catalog
* ``uasnav sweep SPEC [--workers N] [--backend local|ray] [--address ADDR] --out DIR``
* ``uasnav fly --connect URL --camera URL --mission NAME|FILE [--dry-run] [--out DIR]``
* ``uasnav demo --out DIR`` — the residential-block mission, headless, end to end through MAVSDK
* ``uasnav locate``, ``uasnav replay``, ``uasnav bench photos`` — real photos and recorded flights
  (:mod:`uasnav.missions.recorded.commands`)

It also gives ``uasnav bench vision --scene 3d`` and ``uasnav bench realism --scene 3d`` their
frames (the simulator's camera over the 3D scene): vision never imports the simulator, this
package assembles the two.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from uasnav.cli import number_argument


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add this subpackage's subcommands to the `uasnav` parser."""
    mission = subparsers.add_parser("mission", help="run missions from the catalog or a mission file")
    mission_sub = mission.add_subparsers(
        dest="mission_command", metavar="MISSION_COMMAND", parser_class=type(mission)
    )
    mission.set_defaults(handler=lambda args: _help(mission))

    run = mission_sub.add_parser(
        "run",
        help="fly one mission and write its results folder",
        description="Fly a mission: 'sitl' starts the simulator as its own process and flies through MAVSDK "
        "over UDP and the camera stream; 'lockstep' runs the same navigator in-process, deterministically.",
    )
    run.add_argument("mission", help="catalog name (see `uasnav mission list`) or mission YAML file")
    run.add_argument("--mode", choices=("sitl", "lockstep"), default="sitl")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a mission key, e.g. altitude_m=50",
    )
    run.add_argument("--out", type=Path, required=True, help="results folder")
    run.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier run in --out (swapped in once the new run is written)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress display")
    run.set_defaults(handler=_run)

    listing = mission_sub.add_parser("list", help="list the catalog missions")
    listing.set_defaults(handler=_list)

    sweep = subparsers.add_parser(
        "sweep",
        help="run a sweep of missions (conditions x start/goal pairs x seeds)",
        description="Run every combination of a sweep file on local processes or Ray; resumable.",
    )
    sweep.add_argument("spec", type=Path, help="sweep YAML file")
    sweep.add_argument("--out", type=Path, required=True, help="sweep folder (runs/, sweep.csv, heatmap.png)")
    sweep.add_argument(
        "--workers", type=int, default=None, help="parallel runs (default: the file's, else 1)"
    )
    sweep.add_argument(
        "--backend", choices=("local", "ray"), default=None, help="executor (default: the file's)"
    )
    sweep.add_argument(
        "--address", default=None, help="Ray cluster address (default: start a local Ray instance)"
    )
    sweep.add_argument("--mode", choices=("sitl", "lockstep"), default=None, help="override the file's mode")
    sweep.add_argument(
        "--max-runs",
        type=int,
        default=None,
        metavar="N",
        help="run a sweep of more than 10000 runs (the cap that catches a typo in seeds)",
    )
    sweep.set_defaults(handler=_sweep)

    fly = subparsers.add_parser(
        "fly",
        help="fly a mission on a real (or simulated) PX4 vehicle through MAVSDK and a camera URL",
        description="The mission flow of `uasnav mission run` on a real vehicle: pre-flight checks (heartbeat, "
        "mode, battery, camera rate and size, start landmark) refuse to arm on failure; Ctrl-C or a lost camera: "
        "hold, then land. Writes the same results folder (result.json, navigation.json, camera.mp4, "
        "telemetry.tlog for udpin:// links, trajectory.png). --dry-run commands nothing and writes fly.json.",
    )
    fly.add_argument(
        "--connect",
        required=True,
        help="MAVSDK connection URL, e.g. udpin://0.0.0.0:14540 or serial:///dev/ttyUSB0:57600",
    )
    fly.add_argument(
        "--camera",
        required=True,
        help="camera URL or device: http://.../stream.mjpg, rtsp://..., /dev/video0, 0",
    )
    fly.add_argument("--mission", required=True, help="catalog name or mission YAML file")
    fly.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    fly.add_argument(
        "--dry-run", action="store_true", help="recognise and decide on the live feed; log, command nothing"
    )
    fly.add_argument(
        "--duration",
        type=number_argument(
            "--duration must be a number of seconds > 0", lambda value: 0 < value < float("inf")
        ),
        default=60.0,
        help="with --dry-run: seconds to observe",
    )
    fly.add_argument(
        "--min-battery",
        type=number_argument("must be a charge fraction in 0..1 (0.5 = 50%)", lambda value: 0 <= value <= 1),
        default=0.5,
        help="refuse to arm below this charge fraction (0..1)",
    )
    fly.add_argument(
        "--out", type=Path, default=None, help="results folder (default: results/fly/<UTC time>, a new one)"
    )
    fly.add_argument("--force", action="store_true", help="replace an earlier run in --out")
    fly.add_argument("--no-progress", action="store_true", help="no progress display")
    fly.set_defaults(handler=_fly)

    demo = subparsers.add_parser(
        "demo",
        help="fly the residential-block mission headless, end to end through MAVSDK, and print the results",
    )
    demo.add_argument(
        "--out", type=Path, default=Path("results/demo"), help="results folder (an earlier demo is replaced)"
    )
    demo.add_argument("--mode", choices=("sitl", "lockstep"), default="sitl")
    demo.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    demo.set_defaults(handler=_demo)
    _install_scene_frames(subparsers)
    from uasnav.missions.recorded.commands import register as register_recorded

    register_recorded(subparsers)  # uasnav locate, uasnav replay, uasnav bench photos


def _install_scene_frames(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Give ``uasnav bench vision --scene 3d`` the simulator's camera as its frame renderer.

    The vision package may not import the simulator (the agent side flies real drones); this
    package assembles the two, so it injects ``uasnav.sim.world_scene.SceneFrames`` here.
    """
    bench = subparsers.choices.get("bench")
    for action in bench._actions if bench is not None else []:
        if isinstance(action, argparse._SubParsersAction):
            for name in ("vision", "realism"):
                command = action.choices.get(name)
                if command is not None:
                    command.set_defaults(scene_frames=_scene_frames)


def _scene_frames(world: Any, tile_footprint_m: Any, tile_size_px: Any, renderer: str) -> Any:
    """The simulator's camera over a world's 3D scene, as a benchmark's frame renderer.

    A tile smaller than the world's matching tile (``uasnav bench realism --tile-px``) is the
    centre of the mission camera's own frame (the world's tile footprint from the cruise
    altitude), so its lean and parallax are the flight's, not those of a camera flown lower.
    """
    from uasnav.sim.world_scene import CroppedSceneFrames, SceneFrames

    world_px = (int(world.tile_spec.match_size_px[0]), int(world.tile_spec.match_size_px[1]))
    size = (int(tile_size_px[0]), int(tile_size_px[1]))
    if size[0] < world_px[0] and size[1] < world_px[1]:
        full = SceneFrames(world, world.tile_spec.match_footprint_m, world_px, scene="3d", renderer=renderer)
        return CroppedSceneFrames(full, size)
    return SceneFrames(world, tile_footprint_m, tile_size_px, scene="3d", renderer=renderer)


def _help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _list(args: argparse.Namespace) -> int:
    from uasnav.missions.spec import catalog_names, resolve_mission

    for name in catalog_names():
        spec = resolve_mission(name)
        print(f"{name:40s} {spec.condition_name:26s} {spec.start} -> {spec.goal}  {spec.description}")
    return 0


def _print_result(result: Any, out: Path) -> None:
    status = {"success": "SUCCESS", "interrupted": "INTERRUPTED", "error": "ERROR"}.get(
        result.status, "FAILED"
    )
    error = "n/a" if result.final_error_m is None else f"{result.final_error_m:.2f} m"
    ratio = "n/a" if result.path_ratio is None else f"{result.path_ratio:.3f}"
    print(f"{status}: {result.reason}")
    print(f"  visited {len(result.landmarks_visited)} landmarks, final error {error}, path / optimum {ratio}")
    print(f"  results: {out.resolve()}")


def _exit_code(result: Any) -> int:
    """0 success, 1 failure or error, 128 + signal number for a run a signal interrupted (as the shell reports it)."""
    from uasnav.signals import signal_exit_code

    code = signal_exit_code(result.signal) if result.status == "interrupted" else None
    if code is not None:
        return code
    return 0 if result.success and result.status == "success" else 1


def _sim_mission(args: argparse.Namespace, name: str, *, force: bool) -> int:
    """``mission run`` and ``demo``: load and check the mission (exit 2), then fly it into ``--out``."""
    from uasnav.missions.plan import check_mission_inputs
    from uasnav.missions.results_folder import recorded_results_folder
    from uasnav.missions.runner import run_mission, write_interrupted_result
    from uasnav.missions.spec import resolve_mission
    from uasnav.signals import stop_on_signals

    spec = resolve_mission(name, args.overrides)
    check_mission_inputs(spec)

    def interrupted(out: Path, signal_name: str) -> None:
        write_interrupted_result(out, spec, mode=args.mode, signal_name=signal_name)

    # Signals are handled from before the results folder's lock is taken: one that comes before
    # the flow's own handling (fly_mission) still ends the run with its result.json written.
    with (
        stop_on_signals(interrupt_while_starting=True) as stop,
        recorded_results_folder(args.out, stop, interrupted, force=force) as out,
    ):
        result = run_mission(spec, out, mode=args.mode, progress=not getattr(args, "no_progress", False))
        stop.started()  # from here a signal only sets the event: the folder is released whole
    _print_result(result, args.out)
    return _exit_code(result)


def _run(args: argparse.Namespace) -> int:
    return _sim_mission(args, args.mission, force=args.force)


def _sweep(args: argparse.Namespace) -> int:
    import signal

    from tqdm import tqdm

    from uasnav.errors import ConfigError
    from uasnav.missions.results_folder import check_sweep_folder
    from uasnav.missions.sweep import (
        DEFAULT_MAX_RUNS,
        check_run_count,
        expand_jobs,
        load_sweep,
        run_sweep,
        validate_jobs,
    )

    spec = load_sweep(
        args.spec, workers=args.workers, backend=args.backend, address=args.address, mode=args.mode
    )
    if args.max_runs is not None and args.max_runs < 1:
        raise ConfigError(f"--max-runs must be at least 1, got {args.max_runs}")
    max_runs = args.max_runs or DEFAULT_MAX_RUNS
    # New, empty or an earlier sweep's (resumed); a folder of anything else is refused naming its files.
    out = check_sweep_folder(args.out)
    count = check_run_count(spec, max_runs)  # counted before anything is expanded
    jobs = expand_jobs(spec, max_runs=max_runs)
    # On a terminal only (disable=None): an error is then one line on a clean stderr.
    with tqdm(
        desc=f"checking the missions of {count} runs",
        unit="mission",
        file=sys.stderr,
        leave=False,
        disable=None,
        mininterval=0.5,
    ) as checking:

        def checked(done: int, total: int) -> None:
            checking.total = total
            checking.update(done - checking.n)

        validate_jobs(jobs, progress=checked)  # one line and exit 2 before the progress bar, not under it
    with tqdm(total=len(jobs), desc="sweep", unit="run", file=sys.stderr) as bar:
        summary = run_sweep(spec, out, progress=lambda job_id: bar.update(1), max_runs=max_runs, checked=True)
    _print_table(summary.table)
    print(
        f"{len(summary.rows)} runs ({summary.skipped} resumed); table: {summary.csv_path}; heatmap: {summary.heatmap_path}"
    )
    if summary.pending:
        print(
            f"{len(summary.pending)} runs have no result yet (not started, running in another process, "
            "or refused: see the warnings)"
        )
    if summary.crashed:
        print(f"{len(summary.crashed)} runs crashed: {', '.join(summary.crashed[:5])}", file=sys.stderr)
    if summary.interrupted_by is not None:
        print(f"sweep interrupted by {summary.interrupted_by}; run it again to resume", file=sys.stderr)
        return 128 + int(signal.Signals[summary.interrupted_by])
    return 1 if summary.crashed or summary.pending else 0


def _print_table(table: list[dict[str, Any]]) -> None:
    from rich.console import Console
    from rich.table import Table

    view = Table(title="sweep summary")
    scenes = any(row.get("scene") for row in table)
    columns = (
        "condition",
        *(("scene",) if scenes else ()),
        "runs",
        "success",
        "median error (m)",
        "median path ratio",
    )
    for column in columns:
        view.add_column(column, justify="left" if column in ("condition", "scene") else "right")
    total_runs = total_ok = 0
    for row in table:
        total_runs += row["runs"]
        total_ok += row["successes"]
        error = row["median_final_error_m"]
        ratio = row["median_path_ratio"]
        view.add_row(
            row["condition"],
            *((row.get("scene", ""),) if scenes else ()),
            str(row["runs"]),
            f"{row['successes']}/{row['runs']} ({100 * row['success_rate']:.0f}%)",
            "-" if error is None else f"{error:.2f}",
            "-" if ratio is None else f"{ratio:.3f}",
        )
    if table:
        view.add_row(
            "all",
            *(("",) if scenes else ()),
            str(total_runs),
            f"{total_ok}/{total_runs} ({100 * total_ok / max(total_runs, 1):.0f}%)",
            "",
            "",
        )
    Console().print(view)


def _fly(args: argparse.Namespace) -> int:
    import datetime as dt
    import signal

    from uasnav.missions.fly import FlyOptions, fly, write_interrupted_dry_run
    from uasnav.missions.plan import check_mission_inputs
    from uasnav.missions.results_folder import recorded_results_folder
    from uasnav.missions.runner import write_interrupted_result
    from uasnav.missions.spec import resolve_mission
    from uasnav.signals import stop_on_signals

    spec = resolve_mission(args.mission, args.overrides)
    check_mission_inputs(spec)
    target = args.out
    if target is None:  # a new folder per flight: a second flight never meets the first one's files
        target = Path("results") / "fly" / dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")

    def interrupted(out: Path, signal_name: str) -> None:
        # A signal before the flight's (or the dry run's) own handling: its record says so.
        if args.dry_run:
            write_interrupted_dry_run(out, signal_name)
        else:
            write_interrupted_result(out, spec, mode="real", signal_name=signal_name)

    # As in _sim_mission: a signal before the flight's own handling (the link, policy and world
    # set-up) unwinds at once, so the folder's lock is released and the exit says which signal.
    with (
        stop_on_signals(interrupt_while_starting=True) as stop,
        recorded_results_folder(
            target, stop, interrupted, record="fly.json" if args.dry_run else "result.json", force=args.force
        ) as out,
    ):
        options = FlyOptions(
            connect_url=args.connect,
            camera_url=args.camera,
            dry_run=args.dry_run,
            dry_run_duration_s=args.duration,
            min_battery=args.min_battery,
            out_dir=out,
            progress=not args.no_progress,
        )
        report = fly(spec, options)
        stop.started()
    print(report.summary)
    print(f"  results: {target.resolve()}")
    if report.interrupted_by is not None:
        return 128 + int(signal.Signals[report.interrupted_by])
    return 0 if report.ok else 1


def _demo(args: argparse.Namespace) -> int:
    print(f"uasnav demo: flying mission 'residential-block' in {args.mode} mode", flush=True)
    return _sim_mission(args, "residential-block", force=True)  # a demo replaces the previous demo
