"""``run_realism``: measure the synthetic and the real rows, judge them, write the report (interruptible)."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uasnav.errors import ConfigError
from uasnav.signals import SignalInterrupt
from uasnav.vision.bench.scoring import load_average
from uasnav.vision.realism.config import RealismConfig
from uasnav.vision.realism.measure import Progress, SceneFramesFactory, iter_real_rows, iter_synthetic_rows
from uasnav.vision.realism.report import write_report
from uasnav.vision.realism.rows import RealismResult, RealismRow, verdicts
from uasnav.vision.threads import set_threads


def run_realism(
    config: RealismConfig,
    out_dir: str | Path,
    *,
    world: Any = None,
    real_paths: Sequence[str | Path] = (),
    real_years: Sequence[int] | None = None,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
    scene_frames: SceneFramesFactory | None = None,
) -> RealismResult:
    """Measure the synthetic rows of ``world`` and the real rows of ``real_paths``; write the report.

    ``scene_frames``: how the 3D rows' frames are rendered (``config.scenes`` with ``"3d"``; see
    :func:`~uasnav.vision.realism.measure.iter_synthetic_rows`).

    Stopped (``stop`` set, by SIGINT or SIGTERM through :func:`uasnav.signals.stop_on_signals`,
    or a ``KeyboardInterrupt``), it writes what it measured so far, marked interrupted, and raises
    :class:`~uasnav.signals.SignalInterrupt` (the CLI exits ``128 + signal``). The stop is polled
    between frames rather than raised by the signal handler: an exception raised at an arbitrary
    line can land inside a library callback (pydantic's serialiser turned it into an error).
    """
    if world is None and not real_paths:
        raise ConfigError("give a world (--world) or real mosaics (--real), or both")
    metadata: dict[str, Any] = {
        "config": config.model_dump(mode="json"),
        "threads": set_threads(config.threads),
        "load_average_1min_at_start": load_average(),
        "cpus": os.cpu_count(),
    }
    rows: list[RealismRow] = []
    start = time.perf_counter()
    try:
        tile_px: tuple[int, int] = tuple(config.tile_px) if config.tile_px is not None else (640, 480)  # type: ignore[assignment]
        if world is not None:
            metadata["world"] = str(getattr(world, "root", "world"))
            if config.tile_px is None:
                tile = world.landmark_tile(world.grid.landmarks[0])
                tile_px = (int(tile.shape[1]), int(tile.shape[0]))
            # Row by row: an interrupted run keeps what it measured.
            rows.extend(
                iter_synthetic_rows(
                    world, config, progress=progress, metadata=metadata, stop=stop, scene_frames=scene_frames
                )
            )
        if real_paths and not (stop is not None and stop.is_set()):
            rows.extend(
                iter_real_rows(
                    real_paths,
                    config,
                    years=real_years,
                    tile_px=tile_px,
                    progress=progress,
                    metadata=metadata,
                    stop=stop,
                )
            )
    except KeyboardInterrupt:
        metadata["interrupted"] = True
        if rows:
            _finish(rows, metadata, config, out_dir, start)
        raise
    if stop is not None and stop.is_set():
        metadata["interrupted"] = True
        if rows:
            _finish(rows, metadata, config, out_dir, start)
        raise SignalInterrupt(getattr(stop, "signum", None) or signal.SIGINT)
    return _finish(rows, metadata, config, out_dir, start)


def _finish(
    rows: list[RealismRow], metadata: dict[str, Any], config: RealismConfig, out_dir: str | Path, start: float
) -> RealismResult:
    metadata["wall_time_s"] = time.perf_counter() - start
    metadata["load_average_1min_at_end"] = load_average()
    result = RealismResult(rows, verdicts(rows, config.tolerance), metadata)
    write_report(result, out_dir, tolerance=config.tolerance)
    return result
