"""Policy checkpoints: weights + config JSON + world identity, loaded with strict checks.

A checkpoint is a folder::

    checkpoint.json   format, training config (env + DCQN), grid, world manifest hash,
                      SHA-256 of the weights and of the landmark observations, training summary
    weights.pt        the DCQN ``state_dict`` (``torch.save``; loaded with ``weights_only=True``)
    landmarks.npz     the landmark observations ``[N, H, W, 3]`` uint8 the policy was trained on,
                      so that ``uasnav eval`` needs no world folder

Anything that does not match — a missing or unparsable file, a changed weights file, a key or
shape the network does not have, a different world or grid — is a
:class:`~uasnav.errors.CheckpointError` that says which and what to do.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from pydantic import ValidationError

from uasnav.agent.dcqn import Dcqn
from uasnav.agent.landmark_images import LandmarkImages
from uasnav.agent.training import TrainingConfig
from uasnav.config import format_validation_error
from uasnav.errors import CheckpointError
from uasnav.world.grid import LandmarkGrid

FORMAT = "uasnav.agent.checkpoint/1"
META_NAME = "checkpoint.json"
WEIGHTS_NAME = "weights.pt"
LANDMARKS_NAME = "landmarks.npz"
#: The world folder's manifest file (``uasnav.world.manifest.MANIFEST_NAME``).
MANIFEST_FILE = "world.json"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def images_hash(images_rgb: npt.NDArray[np.uint8]) -> str:
    """SHA-256 over the shape and bytes of ``[N, H, W, 3]`` observations."""
    array = np.ascontiguousarray(images_rgb)
    return _sha256(repr(array.shape).encode() + array.tobytes())


def world_manifest_hash(world: Any) -> str:
    """Identity of a world build: the world's own hash if it has one, else SHA-256 of its
    ``world.json`` as written (canonical JSON, without build timings and the uasnav version).

    The file, not the validated model, is hashed: a later uasnav that adds a defaulted field to
    the manifest schema must not make every existing checkpoint look foreign.
    """
    own = getattr(world, "manifest_hash", None)
    if isinstance(own, str) and own:
        return own
    data: Any = None
    root = getattr(world, "root", None)
    if root is not None and (Path(root) / MANIFEST_FILE).is_file():
        try:
            data = json.loads((Path(root) / MANIFEST_FILE).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise CheckpointError(
                f"{Path(root) / MANIFEST_FILE}: cannot be read to identify the world ({error})"
            ) from None
    if not isinstance(data, dict):
        manifest = world.manifest
        data = manifest.model_dump(mode="json") if hasattr(manifest, "model_dump") else dict(manifest)
    for volatile in ("build_timings_s", "uasnav_version"):
        data.pop(volatile, None)
    return _sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode())


def grid_record(grid: LandmarkGrid) -> dict[str, float | int]:
    return {
        "rows": grid.rows,
        "cols": grid.cols,
        "spacing_east_m": grid.spacing_east_m,
        "spacing_north_m": grid.spacing_north_m,
        "center_east_m": grid.center_east_m,
        "center_north_m": grid.center_north_m,
    }


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint."""

    path: Path
    net: Dcqn
    config: TrainingConfig
    grid: LandmarkGrid
    images_rgb: npt.NDArray[np.uint8]
    world_manifest_hash: str | None
    world_root: str | None
    images_source: str
    summary: dict[str, Any]


def save_checkpoint(
    path: str | Path,
    net: Dcqn,
    config: TrainingConfig,
    grid: LandmarkGrid,
    images: LandmarkImages | npt.NDArray[np.uint8],
    *,
    world: Any = None,
    summary: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint folder (created if needed; files replaced). Returns the folder."""
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    images_rgb = images.images_rgb if isinstance(images, LandmarkImages) else images
    source = images.source if isinstance(images, LandmarkImages) else "array"
    if net.config != config.network_config():
        raise CheckpointError(
            f"network config {net.config} does not match the training config's {config.network_config()}"
        )
    buffer = io.BytesIO()
    torch.save(net.state_dict(), buffer)
    weights = buffer.getvalue()
    (folder / WEIGHTS_NAME).write_bytes(weights)
    np.savez_compressed(folder / LANDMARKS_NAME, images_rgb=np.asarray(images_rgb))
    meta = {
        "format": FORMAT,
        "training": config.model_dump(mode="json"),
        "dcqn": net.config.model_dump(mode="json"),
        "grid": grid_record(grid),
        "world": {
            "root": None if world is None else str(getattr(world, "root", "")),
            "manifest_hash": None if world is None else world_manifest_hash(world),
        },
        "images_source": source,
        "images_sha256": images_hash(images_rgb),
        "weights_sha256": _sha256(weights),
        "summary": summary or {},
    }
    tmp = folder / (META_NAME + ".tmp")
    tmp.write_text(json.dumps(meta, indent=2, allow_nan=True) + "\n", encoding="utf-8")
    tmp.replace(folder / META_NAME)
    return folder


def load_checkpoint(path: str | Path, *, world: Any = None, grid: LandmarkGrid | None = None) -> Checkpoint:
    """Load and verify a checkpoint; with ``world`` (or ``grid``), also check it matches."""
    folder = Path(path)
    if folder.is_file() and folder.name == META_NAME:
        folder = folder.parent
    meta_path = folder / META_NAME
    if not meta_path.is_file():
        raise CheckpointError(
            f"{str(folder)!r} is not a checkpoint folder (no {META_NAME}); train one with `uasnav train`"
        )
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CheckpointError(
            f"{meta_path}: corrupted, not valid JSON ({error}); retrain or restore the checkpoint"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{meta_path}: format {got!r} is not the supported {FORMAT!r}")
    try:
        training = meta["training"]
        if isinstance(training, dict) and "untried_first" not in training:
            # Written before untried-first exploration existed: that run explored without it.
            training = {**training, "untried_first": False}
        config = TrainingConfig.model_validate(training)
        grid = _grid_from(meta["grid"], grid, meta_path)
        weights_sha = str(meta["weights_sha256"])
        images_sha = str(meta["images_sha256"])
        world_meta = meta["world"]
    except KeyError as error:
        raise CheckpointError(
            f"{meta_path}: missing entry {error} (corrupted or written by another version)"
        ) from None
    except ValidationError as error:
        raise CheckpointError(
            f"{meta_path}: training config invalid: {format_validation_error(error, str(meta_path))}"
        ) from None

    weights_path = folder / WEIGHTS_NAME
    if not weights_path.is_file():
        raise CheckpointError(f"{weights_path} is missing; the checkpoint is incomplete")
    weights = weights_path.read_bytes()
    if _sha256(weights) != weights_sha:
        raise CheckpointError(
            f"{weights_path}: corrupted or changed (SHA-256 {_sha256(weights)[:12]}... but {META_NAME} records "
            f"{weights_sha[:12]}...); restore it or retrain"
        )
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for a bad file
        raise CheckpointError(f"{weights_path}: cannot be read by torch ({error})") from None
    net = Dcqn(config.network_config())
    if not isinstance(state, dict):
        raise CheckpointError(f"{weights_path}: holds a {type(state).__name__}, not a state_dict")
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as error:
        first = str(error).strip().splitlines()
        raise CheckpointError(
            f"{weights_path}: weights do not fit the network in {META_NAME} ({'; '.join(first[:4])}); "
            "the checkpoint mixes files from different runs"
        ) from None
    net.eval()

    landmarks_path = folder / LANDMARKS_NAME
    try:
        with np.load(landmarks_path) as data:
            images_rgb = np.asarray(data["images_rgb"])
    except (OSError, KeyError, ValueError) as error:
        raise CheckpointError(f"{landmarks_path}: missing or corrupted ({error})") from None
    if images_hash(images_rgb) != images_sha:
        raise CheckpointError(
            f"{landmarks_path}: landmark observations changed since training (SHA-256 mismatch)"
        )
    if images_rgb.shape[0] != grid.size:
        raise CheckpointError(
            f"{landmarks_path}: {images_rgb.shape[0]} observations for a {grid.size}-landmark grid"
        )

    recorded_hash = world_meta.get("manifest_hash") if isinstance(world_meta, dict) else None
    if world is not None:
        actual = world_manifest_hash(world)
        if recorded_hash is None:
            raise CheckpointError(
                f"{meta_path}: trained on {meta.get('images_source')!r}, not on a world; cannot be used with "
                f"world {getattr(world, 'root', world)!s}"
            )
        if actual != recorded_hash:
            raise CheckpointError(
                f"{meta_path}: trained on world {world_meta.get('root')!r} (manifest {recorded_hash[:12]}...), but "
                f"world {getattr(world, 'root', '?')!s} has manifest {actual[:12]}...; retrain on this world"
            )
        _grid_from(meta["grid"], world.grid, meta_path)
    return Checkpoint(
        path=folder,
        net=net,
        config=config,
        grid=grid,
        images_rgb=images_rgb,
        world_manifest_hash=recorded_hash,
        world_root=world_meta.get("root") if isinstance(world_meta, dict) else None,
        images_source=str(meta.get("images_source", "unknown")),
        summary=dict(meta.get("summary") or {}),
    )


def _grid_from(record: Any, expected: LandmarkGrid | None, source: Path) -> LandmarkGrid:
    try:
        grid = LandmarkGrid(**record)
    except (TypeError, ValueError) as error:
        raise CheckpointError(f"{source}: grid record {record!r} is invalid ({error})") from None
    if expected is not None and grid != expected:
        raise CheckpointError(
            f"{source}: trained on grid {grid_record(grid)}, asked to use it on {grid_record(expected)}"
        )
    return grid


__all__ = [
    "FORMAT",
    "Checkpoint",
    "grid_record",
    "images_hash",
    "load_checkpoint",
    "save_checkpoint",
    "world_manifest_hash",
]
