"""A dense field learned on the simulator's own frames: issue 21's trained-descriptor candidate.

The dense method (:mod:`uasnav.vision.dense`) correlates a hand-made field (the doubled-angle
gradient orientation) between a live frame and a tile. This module swaps in a field of
``channels`` maps computed by a small convolutional network, trained
(:mod:`uasnav.vision.field_training`) so that the correlation of a flight's field with the map's
peaks at the true shift and nowhere else, over the simulator's seasons, epochs, shadows and
camera effects, with exact correspondences (the simulator knows every pose). The network is tiny
(a few thousand weights, shipped in the package as ``weights/<name>.npz``) and runs on the CPU
through torch's ``conv2d``.

Its input is the grey image's local contrast (:func:`field_input`): the local mean and spread
over ``INPUT_SIGMA_PX`` removed, so that exposure, white balance and the sky light's level are
not what it learns. Its output is centred (each channel's mean over the valid pixels removed) by
the caller, so that a correlation counts aligned structure, not overlap.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from uasnav.errors import ConfigError

#: The local-contrast window (Gaussian sigma, analysis pixels) of the network's input.
INPUT_SIGMA_PX = 6.0
#: A weights file larger than this is refused before it is read (the shipped one is ~30 KB).
MAX_WEIGHTS_BYTES = 8 * 1024 * 1024
WEIGHTS_DIR = Path(__file__).with_name("weights")


@dataclass(frozen=True)
class FieldLayer:
    weight: NDArray[np.float32]  # [out, in, k, k]
    bias: NDArray[np.float32]  # [out]
    dilation: int


@dataclass(frozen=True)
class FieldWeights:
    """The network: convolutions with ReLU between them (none after the last).

    Its input is the local contrast (one channel), or the local contrast and the orientation field
    (three: :func:`network_input`). With ``skip_orientation`` the correlated field is the
    orientation field itself with the network's channels beside it: the network learns what to
    add to the hand-made field (a residual; its last layer starts at zero, so training starts
    from the orientation field's own correlation).
    """

    layers: tuple[FieldLayer, ...]
    name: str = ""
    skip_orientation: bool = False

    @property
    def input_channels(self) -> int:
        return int(self.layers[0].weight.shape[1])

    @property
    def uses_orientation(self) -> bool:
        return self.skip_orientation or self.input_channels == 3

    @property
    def channels(self) -> int:
        return int(self.layers[-1].weight.shape[0])

    @property
    def parameter_count(self) -> int:
        return sum(layer.weight.size + layer.bias.size for layer in self.layers)

    def save(self, path: str | Path, **metadata: Any) -> None:
        arrays: dict[str, Any] = {}
        for i, layer in enumerate(self.layers):
            arrays[f"w{i}"] = layer.weight.astype(np.float32)
            arrays[f"b{i}"] = layer.bias.astype(np.float32)
            arrays[f"d{i}"] = np.array(layer.dilation, np.int32)
        arrays["skip_orientation"] = np.array(int(self.skip_orientation), np.int32)
        arrays["metadata"] = np.array(repr(sorted(metadata.items())))
        np.savez(path, **arrays)


def field_input(gray: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Local contrast of ``gray``: (g - mean) / spread over ``INPUT_SIGMA_PX``, float32."""
    image = gray.astype(np.float32) / 255.0
    mean = cv2.GaussianBlur(image, (0, 0), INPUT_SIGMA_PX)
    centred = image - mean
    spread = np.sqrt(cv2.GaussianBlur(centred * centred, (0, 0), INPUT_SIGMA_PX))
    return (centred / (spread + 0.02)).astype(np.float32)


#: The orientation field's channels are scaled by this as the network's input (|g|^0.5 of a
#: 0-255 image is ~5 on texture, ~10 on a strong edge).
ORIENTATION_INPUT_SCALE = 0.125


def network_input(
    gray: NDArray[np.uint8], weights: FieldWeights, orientation: NDArray[np.float32] | None
) -> NDArray[np.float32]:
    """``[in_channels, H, W]``: the local contrast, and the scaled orientation field if the network takes it."""
    contrast = field_input(gray)[None]
    if weights.input_channels == 1:
        return contrast
    if orientation is None:
        raise ConfigError(f"the field network {weights.name!r} takes the orientation field; none was given")
    return np.concatenate([contrast, ORIENTATION_INPUT_SCALE * orientation]).astype(np.float32)


def weights_path(name_or_path: str) -> Path:
    """A shipped weights name (``weights/NAME.npz``) or a path to a ``.npz``."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".npz":
        return candidate
    return WEIGHTS_DIR / f"{name_or_path}.npz"


def check_npz_size(path: Path, max_bytes: int, what: str) -> None:
    """Refuse a ``.npz`` whose members would decompress to more than ``max_bytes`` (a compressed
    .npz is a zip: its members declare their sizes), before any of it is read. ``what`` names the
    input in the error (the option or setting that gave it)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            size = sum(member.file_size for member in archive.infolist())
    except zipfile.BadZipFile:
        raise ConfigError(f"{what} {path}: not a .npz (numpy's zip of arrays)") from None
    if size > max_bytes:
        raise ConfigError(f"{what} {path}: {size} bytes decompressed, over the {max_bytes}-byte cap")


@functools.lru_cache(maxsize=4)
def load_field_weights(name_or_path: str) -> FieldWeights:
    """The weights of a shipped name or a ``.npz`` path (size-capped before it is read)."""
    path = weights_path(name_or_path)
    shipped = sorted(p.stem for p in WEIGHTS_DIR.glob("*.npz"))
    if not path.is_file():
        raise ConfigError(
            f"dense.field_weights: no weights {str(name_or_path)!r} (looked for {path}); give a .npz "
            f"written by uasnav.vision.field_training or a shipped name: {', '.join(shipped) or 'none'}"
        )
    check_npz_size(path, MAX_WEIGHTS_BYTES, "dense.field_weights:")
    with np.load(path, allow_pickle=False) as data:
        layers: list[FieldLayer] = []
        i = 0
        while f"w{i}" in data:
            weight = np.asarray(data[f"w{i}"], np.float32)
            bias = np.asarray(data[f"b{i}"], np.float32)
            if weight.ndim != 4 or bias.shape != (weight.shape[0],):
                raise ConfigError(
                    f"dense.field_weights: {path} layer {i} has shapes {weight.shape} / {bias.shape}"
                )
            if layers and weight.shape[1] != layers[-1].weight.shape[0]:
                raise ConfigError(f"dense.field_weights: {path} layer {i} takes {weight.shape[1]} channels")
            layers.append(FieldLayer(weight, bias, int(data[f"d{i}"])))
            i += 1
        skip = bool(int(data["skip_orientation"])) if "skip_orientation" in data else False
    if not layers or layers[0].weight.shape[1] not in (1, 3):
        raise ConfigError(
            f"dense.field_weights: {path} holds no network of a grey input (1 channel, or 3 with the orientation field)"
        )
    return FieldWeights(tuple(layers), name=str(name_or_path), skip_orientation=skip)


def receptive_radius_px(weights: FieldWeights) -> int:
    """How far (pixels) an output pixel sees: the border the caller must treat as unreliable."""
    return sum(layer.dilation * (layer.weight.shape[-1] // 2) for layer in weights.layers)


def learned_field(
    gray: NDArray[np.uint8], weights: FieldWeights, orientation: NDArray[np.float32] | None = None
) -> NDArray[np.float32]:
    """``[channels, H, W]`` float32: the network's field of ``gray`` (not yet centred);
    ``orientation``: the orientation field of ``gray``, for a network that takes it."""
    import torch

    x = torch.from_numpy(network_input(gray, weights, orientation))[None]
    with torch.no_grad():
        for index, layer in enumerate(weights.layers):
            pad = layer.dilation * (layer.weight.shape[-1] // 2)
            x = torch.nn.functional.pad(x, (pad, pad, pad, pad), mode="replicate")
            x = torch.nn.functional.conv2d(
                x, torch.from_numpy(layer.weight), torch.from_numpy(layer.bias), dilation=layer.dilation
            )
            if index < len(weights.layers) - 1:
                x = torch.relu(x)
    return np.ascontiguousarray(x[0].numpy(), dtype=np.float32)


def centred(field: NDArray[np.float32], valid: NDArray[np.bool_] | None = None) -> NDArray[np.float32]:
    """Each channel's mean over the valid pixels removed, and the invalid ones zeroed."""
    if valid is None:
        return (field - field.mean(axis=(1, 2), keepdims=True)).astype(np.float32)
    mask = valid.astype(np.float32)
    count = max(1.0, float(mask.sum()))
    means = (field * mask[None]).sum(axis=(1, 2), keepdims=True) / count
    return ((field - means) * mask[None]).astype(np.float32)


def initial_weights(
    rng: np.random.Generator,
    *,
    hidden: int = 16,
    channels: int = 8,
    dilations: tuple[int, ...] = (1, 2, 2, 1),
    orientation_input: bool = False,
    skip_orientation: bool = False,
) -> FieldWeights:
    """He-initialised weights of the default architecture (5x5 first, then 3x3 layers); with
    ``skip_orientation`` the last layer starts at zero (training starts from the orientation field)."""
    layers = []
    inputs = 3 if orientation_input else 1
    for index, dilation in enumerate(dilations):
        outputs = channels if index == len(dilations) - 1 else hidden
        kernel = 5 if index == 0 else 3
        std = math.sqrt(2.0 / (inputs * kernel * kernel))
        weight = rng.normal(0.0, std, (outputs, inputs, kernel, kernel)).astype(np.float32)
        if skip_orientation and index == len(dilations) - 1:
            weight = np.zeros_like(weight)
        layers.append(FieldLayer(weight, np.zeros(outputs, np.float32), dilation))
        inputs = outputs
    return FieldWeights(tuple(layers), skip_orientation=skip_orientation)


__all__ = [
    "INPUT_SIGMA_PX",
    "FieldLayer",
    "FieldWeights",
    "centred",
    "check_npz_size",
    "field_input",
    "initial_weights",
    "learned_field",
    "load_field_weights",
    "network_input",
    "receptive_radius_px",
    "weights_path",
]
