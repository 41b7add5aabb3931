"""Train the dense method's learned field on the simulator's own frames (issue 21).

The simulator is the training ground: a world's map (its ``reference`` tiles) and its flights
under seasons, hours, weather and epochs of change, rendered with the drone camera's effects, at
seeded poses whose correspondence with the map is exact. Every training pair is what the dense
method sees in flight: the flight frame de-rotated by the compass and scaled by the altimeter
into a tile's analysis pixels (:func:`uasnav.vision.dense.warp_live`, the very code the
recogniser runs), the tile at the same analysis width, and the true shift between them.

The loss is the decision's own statistic, made differentiable: the correlation surface of the
two fields over every shift that keeps the frame's centre on the tile, standardised, through a
softmax with a learned temperature, against a target of a Gaussian (``target_sigma_px``) at the
true shift. A field that lowers it makes the right shift's peak stand out from every other
shift's, which is what the peak ratio measures.

Train on a world of another seed than the one the benchmark judges (held-out layout), e.g.::

    uasnav world build --seed 1 --out W1
    python -m uasnav.vision.field_training --world W1 --out dense-field.npz

SIGINT or SIGTERM stop it between steps; the weights so far are written.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError
from uasnav.vision.dense import DenseConfig, DenseFrame, DenseReference, correlation_size, spectrum, warp_live
from uasnav.vision.learned_field import FieldLayer, FieldWeights, check_npz_size, field_input, initial_weights

logger = logging.getLogger(__name__)

#: Seasons, hours and weather of the training flights (the world's condition names), and the
#: years between map and flight they are drawn with.
DEFAULT_EPOCHS_YEARS = (1, 2, 3, 4, 6, 8, 10)


@dataclass(frozen=True)
class TrainingPair:
    """A flight frame in a tile's analysis pixels and the tile, with the true shift between them."""

    live: NDArray[np.float32]  # field_input of the warped frame
    valid: NDArray[np.bool_]
    tile: NDArray[np.float32]  # field_input of the tile at the analysis width
    shift_xy: tuple[float, float]  # frame pixel p lies at tile pixel p + shift
    condition: str
    #: The grey images themselves (the orientation field's baseline needs them); None in pairs
    #: made without images.
    live_gray: NDArray[np.uint8] | None = None
    tile_gray: NDArray[np.uint8] | None = None
    #: The orientation fields (the dense method's own, at the tile's analysis width; the live
    #: one zero outside ``valid``): the input or the skip path of a network that uses them.
    live_orientation: NDArray[np.float32] | None = None
    tile_orientation: NDArray[np.float32] | None = None


def make_pair(
    live_gray: NDArray[np.uint8],
    valid: NDArray[np.bool_],
    tile_gray: NDArray[np.uint8],
    shift_xy: tuple[float, float],
    condition: str,
    config: DenseConfig | None = None,
) -> TrainingPair:
    """A pair with every input a network may take, computed as the recogniser computes them."""
    from uasnav.vision.dense import orientation_field

    config = config or DenseConfig()
    width = tile_gray.shape[1]
    return TrainingPair(
        field_input(live_gray),
        valid,
        field_input(tile_gray),
        shift_xy,
        condition,
        live_gray=live_gray,
        tile_gray=tile_gray,
        live_orientation=orientation_field(live_gray, config, width) * valid[None].astype(np.float32),
        tile_orientation=orientation_field(tile_gray, config, width),
    )


def true_shift_xy(
    offset_east_m: float,
    offset_north_m: float,
    *,
    tile_size_px: tuple[int, int],
    tile_gsd_m: float,
    analysis_from_tile: float,
    live_size_px: tuple[int, int],
) -> tuple[float, float]:
    """The shift (analysis pixels) that puts the frame's centre on the vehicle's point of the tile."""
    tile_x = (tile_size_px[0] - 1) / 2.0 + offset_east_m / tile_gsd_m
    tile_y = (tile_size_px[1] - 1) / 2.0 - offset_north_m / tile_gsd_m
    # Pixel centres: analysis = (tile + 0.5) * f - 0.5.
    ax = (tile_x + 0.5) * analysis_from_tile - 0.5
    ay = (tile_y + 0.5) * analysis_from_tile - 0.5
    return (ax - (live_size_px[0] - 1) / 2.0, ay - (live_size_px[1] - 1) / 2.0)


def draw_pairs(
    source: Any,
    conditions: Sequence[str],
    frames_per_condition: int,
    rng: np.random.Generator,
    *,
    analysis_widths_px: Sequence[int] = (256, 128),
    config: DenseConfig | None = None,
    stop: Any = None,
) -> list[TrainingPair]:
    """Seeded training pairs from a :class:`uasnav.vision.bench.BenchSource` (flat frames); a set
    ``stop`` event ends the drawing between frames (the pairs so far are returned)."""
    from uasnav.vision.bench.sampling import draw_samples
    from uasnav.vision.features import gray_from_rgb

    config = config or DenseConfig()
    pairs: list[TrainingPair] = []
    tile_cache: dict[tuple[str, int], tuple[NDArray[np.uint8], float, tuple[int, int]]] = {}
    for condition in conditions:
        mosaic = source.flight_mosaic(condition) if source.render_frame is None else None
        samples = draw_samples(source.grid, condition, frames_per_condition, rng, heading_free=False)
        for sample in samples:
            if stop is not None and stop.is_set():
                return pairs
            width = int(analysis_widths_px[int(rng.integers(len(analysis_widths_px)))])
            key = (sample.landmark_id, width)
            if key not in tile_cache:
                tile_gray = gray_from_rgb(source.load_tile_rgb(sample.landmark_id))
                factor = width / tile_gray.shape[1]
                size = (width, max(8, round(tile_gray.shape[0] * factor)))
                small = cv2.resize(tile_gray, size, interpolation=cv2.INTER_AREA)
                tile_cache[key] = (small, factor, size)  # type: ignore[assignment]
            tile_small, factor, size = tile_cache[key]
            bgr = source.frame(
                sample.east_m, sample.north_m, sample.heading_ned_rad, sample.scale, condition, mosaic, rng
            )
            live = warp_live(
                cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY),  # type: ignore[arg-type]
                heading_ned_rad=sample.heading_ned_rad,
                tile_px_per_live_px=sample.scale,
                reference_size_px=size,
                analysis_from_tile=factor,
                config=config,
            )
            shift = true_shift_xy(
                sample.true_offset_east_m,
                sample.true_offset_north_m,
                tile_size_px=source.tile_size_px,
                tile_gsd_m=source.tile_gsd_m,
                analysis_from_tile=factor,
                live_size_px=(live.gray.shape[1], live.gray.shape[0]),
            )
            pairs.append(make_pair(live.gray, live.valid, tile_small, shift, condition, config))
    return pairs


def save_pairs(path: str | Path, pairs: Sequence[TrainingPair]) -> None:
    """All pairs in one ``.npz`` (arrays per pair), to train again without rendering again."""
    arrays: dict[str, Any] = {}
    for i, pair in enumerate(pairs):
        arrays[f"live{i}"] = pair.live_gray
        arrays[f"valid{i}"] = pair.valid
        arrays[f"tile{i}"] = pair.tile_gray
    arrays["shifts"] = np.array([p.shift_xy for p in pairs], np.float64)
    arrays["conditions"] = np.array([p.condition for p in pairs])
    np.savez_compressed(path, **arrays)


def load_pairs(path: str | Path, max_bytes: int = 2 * 1024**3) -> list[TrainingPair]:
    """Pairs written by :func:`save_pairs`; what the file would decompress to is capped before
    anything is read (a compressed .npz is a zip: its members declare their sizes)."""
    check_npz_size(Path(path), max_bytes, "--pairs")
    with np.load(path, allow_pickle=False) as data:
        shifts = data["shifts"]
        conditions = [str(c) for c in data["conditions"]]
        pairs = []
        for i, condition in enumerate(conditions):
            live = np.asarray(data[f"live{i}"], np.uint8)
            tile = np.asarray(data[f"tile{i}"], np.uint8)
            valid = np.asarray(data[f"valid{i}"], bool)
            pairs.append(make_pair(live, valid, tile, (float(shifts[i, 0]), float(shifts[i, 1])), condition))
    return pairs


def _network(weights: FieldWeights) -> Any:
    import torch

    class FieldNet(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.convs: list[Any] = []
            self.dilations = [layer.dilation for layer in weights.layers]
            for index, layer in enumerate(weights.layers):
                out, inp, k, _ = layer.weight.shape
                conv: Any = torch.nn.Conv2d(inp, out, k, dilation=layer.dilation)
                with torch.no_grad():
                    conv.weight.copy_(torch.from_numpy(layer.weight))
                    conv.bias.copy_(torch.from_numpy(layer.bias))
                self.add_module(f"conv{index}", conv)  # registered: its parameters train
                self.convs.append(conv)
            self.log_temperature = torch.nn.Parameter(torch.tensor(math.log(3.0)))
            self.skip_orientation = weights.skip_orientation
            self.orientation_input = weights.input_channels == 3

        def forward(self, x: Any) -> Any:
            for index, (conv, dilation) in enumerate(zip(self.convs, self.dilations, strict=True)):
                pad = dilation * (int(conv.kernel_size[0]) // 2)
                x = torch.nn.functional.pad(x, (pad, pad, pad, pad), mode="replicate")
                x = conv(x)
                if index < len(self.convs) - 1:
                    x = torch.relu(x)
            return x

        def weights(self) -> FieldWeights:
            return FieldWeights(
                tuple(
                    FieldLayer(
                        conv.weight.detach().numpy().astype(np.float32).copy(),
                        conv.bias.detach().numpy().astype(np.float32).copy(),
                        dilation,
                    )
                    for conv, dilation in zip(self.convs, self.dilations, strict=True)
                ),
                skip_orientation=self.skip_orientation,
            )

    return FieldNet()


def _shift_window(
    tile_size: tuple[int, int], live_size: tuple[int, int]
) -> tuple[NDArray[Any], NDArray[Any]]:
    """The shifts with the frame's centre on the tile (as :func:`uasnav.vision.dense.correlate`)."""
    cx, cy = (live_size[0] - 1) / 2.0, (live_size[1] - 1) / 2.0
    us = np.arange(math.ceil(-cx), math.floor(tile_size[0] - 1 - cx) + 1)
    vs = np.arange(math.ceil(-cy), math.floor(tile_size[1] - 1 - cy) + 1)
    return us, vs


def pair_loss(net: Any, pair: TrainingPair, *, target_sigma_px: float = 1.0) -> tuple[Any, bool]:
    """The pair's cross-entropy (see the module docstring) and whether its surface peaks at the truth."""
    import torch

    from uasnav.vision.learned_field import ORIENTATION_INPUT_SCALE

    def inputs(contrast: NDArray[np.float32], orientation: NDArray[np.float32] | None) -> Any:
        x = torch.from_numpy(contrast)[None]
        if net.orientation_input:
            if orientation is None:
                raise ConfigError("this network takes the orientation field; the pair has none")
            x = torch.cat([x, ORIENTATION_INPUT_SCALE * torch.from_numpy(orientation)])
        return x[None]

    live = net(inputs(pair.live, pair.live_orientation))[0]
    tile = net(inputs(pair.tile, pair.tile_orientation))[0]
    mask = torch.from_numpy(pair.valid.astype(np.float32))[None]
    live = (live - (live * mask).sum(dim=(1, 2), keepdim=True) / mask.sum().clamp(min=1.0)) * mask
    tile = tile - tile.mean(dim=(1, 2), keepdim=True)
    if net.skip_orientation:
        if pair.live_orientation is None or pair.tile_orientation is None:
            raise ConfigError("a network beside the orientation field needs pairs with it")
        live = torch.cat([torch.from_numpy(pair.live_orientation), live])
        tile = torch.cat([torch.from_numpy(pair.tile_orientation), tile])
    th, tw = tile.shape[1:]
    lh, lw = live.shape[1:]
    size = (th + lh, tw + lw)
    surface = torch.fft.irfft2(
        (torch.fft.rfft2(tile, s=size) * torch.conj(torch.fft.rfft2(live, s=size))).sum(dim=0), s=size
    )
    us, vs = _shift_window((tw, th), (lw, lh))
    window = surface[torch.from_numpy(vs % size[0])][:, torch.from_numpy(us % size[1])]
    z = (window - window.mean()) / (window.std() + 1e-6)
    logits = (z * net.log_temperature.exp()).flatten()
    grid_v, grid_u = np.meshgrid(vs, us, indexing="ij")
    d2 = (grid_u - pair.shift_xy[0]) ** 2 + (grid_v - pair.shift_xy[1]) ** 2
    target = np.exp(-0.5 * d2 / target_sigma_px**2).ravel()
    if target.sum() <= 0.0:
        raise ConfigError("a training pair's true shift is off its tile")
    target_t = torch.from_numpy((target / target.sum()).astype(np.float32))
    loss = -(target_t * torch.log_softmax(logits, dim=0)).sum()
    best = int(torch.argmax(logits))
    hit = math.hypot(grid_u.ravel()[best] - pair.shift_xy[0], grid_v.ravel()[best] - pair.shift_xy[1]) <= 2.0
    return loss, hit


def orientation_peak_at_truth(pairs: Sequence[TrainingPair], config: DenseConfig | None = None) -> float:
    """The baseline: the fraction of pairs where the orientation field's correlation (the dense
    method's own, :func:`uasnav.vision.dense.correlate`) peaks within 2 px of the truth."""
    from uasnav.vision.dense import correlate, image_field

    config = config or DenseConfig()
    usable = [p for p in pairs if p.live_gray is not None and p.tile_gray is not None]
    if not usable:
        return math.nan
    hits = 0
    for pair in usable:
        assert pair.live_gray is not None and pair.tile_gray is not None
        width = pair.tile_gray.shape[1]
        size = correlation_size((width, pair.tile_gray.shape[0]), config)
        tile_field = image_field(pair.tile_gray, config, width)
        live_field = image_field(pair.live_gray, config, width, pair.valid)
        reference = DenseReference(
            tuple(spectrum(c, size) for c in tile_field), (width, pair.tile_gray.shape[0]), 1.0
        )
        frame = DenseFrame(
            tuple(spectrum(c, size) for c in live_field),
            (pair.live_gray.shape[1], pair.live_gray.shape[0]),
            np.eye(2, 3),
        )
        found = correlate(frame, reference, config)
        hits += int(found is not None and math.dist(found.shift_xy, pair.shift_xy) <= 2.0)
    return hits / len(usable)


@dataclass(frozen=True)
class TrainingReport:
    steps: int
    pairs: int
    held_out_pairs: int
    train_loss: float
    held_out_loss: float
    held_out_peak_at_truth: float
    initial_held_out_peak_at_truth: float
    held_out_orientation_peak_at_truth: float
    seconds: float
    stopped_by: str | None


def evaluate(net: Any, pairs: Sequence[TrainingPair]) -> tuple[float, float]:
    """Mean loss and the fraction of pairs whose surface peaks within 2 px of the truth."""
    import torch

    if not pairs:
        return math.nan, math.nan
    losses, hits = [], 0
    with torch.no_grad():
        for pair in pairs:
            loss, hit = pair_loss(net, pair)
            losses.append(float(loss))
            hits += int(hit)
    return float(np.mean(losses)), hits / len(pairs)


def train_field(
    pairs: Sequence[TrainingPair],
    held_out: Sequence[TrainingPair],
    *,
    steps: int,
    batch: int = 8,
    learning_rate: float = 3e-3,
    seed: int = 0,
    initial: FieldWeights | None = None,
    stop: Any = None,
) -> tuple[FieldWeights, TrainingReport]:
    """Adam over ``steps`` batches of pairs; the weights and a report (held-out loss and hit rate)."""
    import torch

    if not pairs:
        raise ConfigError("no training pairs: give --frames above 0 and at least one condition")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = _network(initial or initial_weights(rng))
    initial_loss, initial_hits = evaluate(net, held_out)
    logger.info(
        "held out before training: loss %.3f, peak at the truth %.1f %%", initial_loss, 100 * initial_hits
    )
    optimiser = torch.optim.Adam(net.parameters(), lr=learning_rate)
    start = time.monotonic()
    recent: list[float] = []
    done = 0
    for step in range(steps):
        if stop is not None and stop.is_set():
            break
        optimiser.zero_grad()
        total = 0.0
        for index in rng.integers(len(pairs), size=batch):
            loss, _ = pair_loss(net, pairs[int(index)])
            (loss / batch).backward()
            total += float(loss.detach()) / batch
        optimiser.step()
        done = step + 1
        recent = [*recent, total][-50:]
        if done == 1:
            logger.info("step 1 / %d done in %.1f s", steps, time.monotonic() - start)
        if done % 50 == 0:
            logger.info("step %d / %d: train loss %.3f (last 50)", done, steps, float(np.mean(recent)))
    held_loss, held_hits = evaluate(net, held_out)
    logger.info(
        "held out after %d steps: loss %.3f, peak at the truth %.1f %%", done, held_loss, 100 * held_hits
    )
    report = TrainingReport(
        steps=done,
        pairs=len(pairs),
        held_out_pairs=len(held_out),
        train_loss=float(np.mean(recent)) if recent else math.nan,
        held_out_loss=held_loss,
        held_out_peak_at_truth=held_hits,
        initial_held_out_peak_at_truth=initial_hits,
        held_out_orientation_peak_at_truth=orientation_peak_at_truth(held_out),
        seconds=time.monotonic() - start,
        stopped_by=None if stop is None or not stop.is_set() else (stop.signal_name or "signal"),
    )
    return net.weights(), report


def training_conditions(base_conditions: Sequence[str], count: int, rng: np.random.Generator) -> list[str]:
    """``count`` distinct seeded '<condition>+<N>y' names over the world's conditions."""
    names = [f"{c}+{y}y" for c in base_conditions for y in DEFAULT_EPOCHS_YEARS]
    if count > len(names):
        raise ConfigError(f"--conditions-count {count}: the world has {len(names)} condition-epochs")
    return [names[int(i)] for i in rng.choice(len(names), size=count, replace=False)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--world", required=True, help="a world folder (build it with another seed than the judged one)"
    )
    parser.add_argument("--out", required=True, help="the weights file to write (.npz); refused if it exists")
    parser.add_argument(
        "--conditions-count", type=int, default=14, help="condition-epochs drawn for training"
    )
    parser.add_argument("--frames", type=int, default=40, help="frames per condition and tile size")
    parser.add_argument(
        "--tile-px",
        type=int,
        nargs=2,
        action="append",
        default=None,
        help="tile sizes (W H) of the map, repeatable (default 640 480 and 256 192)",
    )
    parser.add_argument(
        "--pairs",
        default=None,
        help="a .npz of training pairs: read if it exists (no rendering), else written after drawing",
    )
    parser.add_argument("--hidden", type=int, default=16, help="channels of the hidden layers")
    parser.add_argument("--channels", type=int, default=8, help="channels of the field")
    parser.add_argument(
        "--dilations", default="1,2,2,1", help="the layers' dilations (the first is 5x5, the rest 3x3)"
    )
    parser.add_argument(
        "--orientation-input", action="store_true", help="the network also takes the orientation field"
    )
    parser.add_argument(
        "--skip-orientation",
        action="store_true",
        help="correlate the orientation field with the network's channels beside it (a learned residual)",
    )
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--learning-rate", type=float, default=3e-3)
    parser.add_argument("--held-out-fraction", type=float, default=0.15)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    import torch

    from uasnav.signals import signal_exit_code, stop_on_signals
    from uasnav.vision.bench.sources import source_from_world, source_from_world_mosaics
    from uasnav.world import load_world

    out = Path(args.out)
    if out.suffix != ".npz":
        raise ConfigError(f"--out {out}: give a .npz path")
    for path in (out, out.with_suffix(".json")):
        if path.exists():
            raise ConfigError(
                f"--out: {path} exists; this command does not overwrite a file it did not write"
            )
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    world = load_world(args.world)
    base = source_from_world(world)
    conditions = training_conditions(base.conditions, args.conditions_count, rng)
    tile_sizes = [tuple(t) for t in (args.tile_px or [(640, 480), (256, 192)])]
    with stop_on_signals() as stop:
        pairs: list[TrainingPair] = []
        if args.pairs and Path(args.pairs).is_file():
            pairs = load_pairs(args.pairs)
            conditions = sorted({p.condition for p in pairs})
            logger.info("read %d pairs from %s", len(pairs), args.pairs)
        else:
            for tile_size in tile_sizes:
                source = (
                    base
                    if tile_size == tuple(base.tile_size_px)
                    else source_from_world_mosaics(world, base.conditions, tile_size_px=tile_size)  # type: ignore[arg-type]
                )
                logger.info(
                    "drawing %d pairs at %s px tiles over %d conditions",
                    args.frames * len(conditions),
                    tile_size,
                    len(conditions),
                )
                pairs += draw_pairs(source, conditions, args.frames, rng, stop=stop)
                if stop.is_set():
                    break
            if args.pairs and not stop.is_set():
                save_pairs(args.pairs, pairs)
        if not pairs and stop.is_set():
            print(f"stopped by {stop.signal_name} before any training pair was drawn; nothing written")
            return signal_exit_code(stop.signal_name) or 1
        order = rng.permutation(len(pairs))
        held_count = round(args.held_out_fraction * len(pairs))
        held_out = [pairs[int(i)] for i in order[:held_count]]
        training = [pairs[int(i)] for i in order[held_count:]]
        dilations = tuple(int(d) for d in args.dilations.split(","))
        initial = initial_weights(
            np.random.default_rng(args.seed),
            hidden=args.hidden,
            channels=args.channels,
            dilations=dilations,
            orientation_input=args.orientation_input,
            skip_orientation=args.skip_orientation,
        )
        weights, report = train_field(
            training,
            held_out,
            steps=args.steps,
            batch=args.batch,
            learning_rate=args.learning_rate,
            seed=args.seed,
            initial=initial,
            stop=stop,
        )
    metadata = {
        "world": str(args.world),
        "world_seed": world.manifest.spec.seed,
        "builder_version": world.manifest.builder_version,
        "conditions": conditions,
        "tile_sizes": tile_sizes,
        "architecture": {
            "hidden": args.hidden,
            "channels": args.channels,
            "dilations": args.dilations,
            "orientation_input": args.orientation_input,
            "skip_orientation": args.skip_orientation,
        },
        "parameters": weights.parameter_count,
        **report.__dict__,
    }
    weights.save(out, **{k: json.dumps(v, default=str) for k, v in metadata.items()})
    out.with_suffix(".json").write_text(json.dumps(metadata, indent=2, default=str), encoding="utf-8")
    print(json.dumps(metadata, indent=2, default=str))
    return signal_exit_code(report.stopped_by) or 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())


__all__ = [
    "TrainingPair",
    "TrainingReport",
    "draw_pairs",
    "evaluate",
    "pair_loss",
    "train_field",
    "true_shift_xy",
]
