"""The dense method's learned field (issue 21's trained candidate) and its trainer."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from vision_synthetic import TILE_GSD_M, SmallWorld

from uasnav.errors import ConfigError
from uasnav.vision.dense import DenseConfig, correlate, dense_frame, dense_reference
from uasnav.vision.field_training import (
    TrainingPair,
    draw_pairs,
    evaluate,
    orientation_peak_at_truth,
    train_field,
    true_shift_xy,
)
from uasnav.vision.learned_field import (
    FieldWeights,
    field_input,
    initial_weights,
    learned_field,
    load_field_weights,
)
from uasnav.vision.recognizer import PRESETS, LandmarkRecognizer

SHIPPED = "dense-field-v1"


def test_the_shipped_weights_load_small_enough_to_ship() -> None:
    weights = load_field_weights(SHIPPED)
    assert weights.layers[0].weight.shape[1] == 1, "one grey input channel"
    assert 1_000 < weights.parameter_count < 50_000
    field = learned_field(np.full((48, 64), 128, np.uint8), weights)
    assert field.shape == (weights.channels, 48, 64) and field.dtype == np.float32


def test_bad_weights_are_refused_naming_the_file(tmp_path, monkeypatch) -> None:
    with pytest.raises(ConfigError, match=r"no weights 'nope'.*dense-field-v1"):
        load_field_weights("nope")
    path = tmp_path / "two-inputs.npz"
    np.savez(path, w0=np.zeros((4, 2, 3, 3), np.float32), b0=np.zeros(4, np.float32), d0=np.array(1))
    with pytest.raises(ConfigError, match="no network of a grey input"):
        load_field_weights(str(path))
    path = tmp_path / "bad-bias.npz"
    np.savez(path, w0=np.zeros((4, 1, 3, 3), np.float32), b0=np.zeros(3, np.float32), d0=np.array(1))
    with pytest.raises(ConfigError, match="layer 0 has shapes"):
        load_field_weights(str(path))
    import uasnav.vision.learned_field as module

    good = tmp_path / "good.npz"
    initial_weights(np.random.default_rng(0), hidden=4, channels=2).save(good)
    monkeypatch.setattr(module, "MAX_WEIGHTS_BYTES", 100)
    with pytest.raises(ConfigError, match="over the 100-byte cap"):
        load_field_weights(str(good))


def test_saved_weights_load_back_exactly(tmp_path) -> None:
    weights = initial_weights(np.random.default_rng(3), hidden=6, channels=3)
    path = tmp_path / "w.npz"
    weights.save(path, note="test")
    loaded = load_field_weights(str(path))
    assert [layer.dilation for layer in loaded.layers] == [layer.dilation for layer in weights.layers]
    for a, b in zip(weights.layers, loaded.layers, strict=True):
        np.testing.assert_array_equal(a.weight, b.weight)
    gray = np.random.default_rng(1).integers(0, 255, (30, 40), dtype=np.uint8)
    np.testing.assert_array_equal(learned_field(gray, weights), learned_field(gray, loaded))


def test_the_true_shift_is_where_the_orientation_field_peaks(small_world: SmallWorld) -> None:
    """The trainer's target (true_shift_xy) is the shift the dense method finds on a clear frame."""
    config = DenseConfig(search_steps=1)
    lm = small_world.grid.landmark("r1c1")
    reference = dense_reference(cv2.cvtColor(small_world.tile("r1c1"), cv2.COLOR_RGB2GRAY), config)
    for d_east, d_north, scale in ((5.0, -3.0, 1.0), (-9.0, 6.0, 1.15), (12.0, 8.0, 0.85)):
        bgr = small_world.observe(lm.center_east_m + d_east, lm.center_north_m + d_north, scale=scale)
        frame = dense_frame(
            cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY),
            heading_ned_rad=0.0,
            tile_px_per_live_px=scale,
            reference=reference,
            config=config,
        )
        found = correlate(frame, reference, config)
        assert found is not None
        expected = true_shift_xy(
            d_east,
            d_north,
            tile_size_px=(640, 480),
            tile_gsd_m=TILE_GSD_M,
            analysis_from_tile=reference.analysis_from_tile,
            live_size_px=frame.size_px,
        )
        assert math.dist(found.shift_xy, expected) < 0.7


def test_the_shipped_field_recognises_and_places_a_changed_frame(small_world: SmallWorld) -> None:
    """The learned field in the dense recogniser: the flight (cars moved, lawns retinted) is
    recognised and placed within 0.3 m; a frame of elsewhere is refused."""
    config = PRESETS["dense-learned"].replaced(dense_fallback=False, cell_half_extent_m=(20.0, 15.0))
    assert config.dense.field == "learned"
    assert config.calibration.peak_ratio != PRESETS["dense"].calibration.peak_ratio, "its own evidence model"
    ids = [lm.id for lm in small_world.grid.landmarks]
    recognizer = LandmarkRecognizer.from_tiles(
        small_world.tile, ids, gsd_m=TILE_GSD_M, config=config, centers_enu_m=small_world.centers
    )
    lm = small_world.grid.landmark("r1c1")
    candidates = ["r1c1", "r0c1", "r2c1", "r1c0", "r1c2"]
    frame = small_world.observe(lm.center_east_m + 5.0, lm.center_north_m - 3.0)
    result = recognizer.recognise(frame, candidates, heading_ned_rad=0.0, gsd_m=TILE_GSD_M)
    assert result is not None and result.landmark_id == "r1c1"
    assert result.best.offset_east_m == pytest.approx(5.0, abs=0.3)
    assert result.best.offset_north_m == pytest.approx(-3.0, abs=0.3)
    # Textured noise has no place on the map.
    noise = np.random.default_rng(5).integers(0, 255, frame.shape, dtype=np.uint8)
    noise = cv2.GaussianBlur(noise, (0, 0), 2.0)
    assert recognizer.recognise(noise, candidates, heading_ned_rad=0.0, gsd_m=TILE_GSD_M) is None


def test_a_residual_field_starts_as_the_orientation_field(small_world: SmallWorld, tmp_path) -> None:
    """Beside the orientation field with its last layer at zero, the learned field correlates
    exactly as the orientation field does: training starts from the hand-made method."""
    path = tmp_path / "residual.npz"
    initial_weights(
        np.random.default_rng(2), hidden=6, channels=3, orientation_input=True, skip_orientation=True
    ).save(path)
    lm = small_world.grid.landmark("r1c1")
    tile_gray = cv2.cvtColor(small_world.tile("r1c1"), cv2.COLOR_RGB2GRAY)
    live_gray = cv2.cvtColor(
        small_world.observe(lm.center_east_m + 7.0, lm.center_north_m + 2.0), cv2.COLOR_BGR2GRAY
    )
    found = {}
    for field in ("orientation", "learned"):
        config = DenseConfig(search_steps=1, field=field, field_weights=str(path))
        reference = dense_reference(tile_gray, config)
        assert len(reference.spectra) == (2 if field == "orientation" else 5)
        frame = dense_frame(
            live_gray, heading_ned_rad=0.0, tile_px_per_live_px=1.0, reference=reference, config=config
        )
        found[field] = correlate(frame, reference, config)
    assert found["orientation"] is not None and found["learned"] is not None
    assert found["learned"].shift_xy == pytest.approx(found["orientation"].shift_xy, abs=1e-3)
    assert found["learned"].peak_ratio == pytest.approx(found["orientation"].peak_ratio, rel=1e-4)


def _inverted_pairs(count: int, rng: np.random.Generator) -> list[TrainingPair]:
    """A map texture and a 'flight' of it with its contrast inverted (a season that turns dark
    lawns bright) and noise added, at known shifts."""
    pairs = []
    for _ in range(count):
        texture = cv2.GaussianBlur(rng.normal(128, 60, (80, 96)).clip(0, 255).astype(np.uint8), (0, 0), 1.5)
        x0, y0 = int(rng.integers(8, 40)), int(rng.integers(8, 32))
        crop = texture[y0 : y0 + 40, x0 : x0 + 48]
        flight = (255 - crop).astype(np.float32) + rng.normal(0, 12, crop.shape)
        live = flight.clip(0, 255).astype(np.uint8)
        shift = (float(x0), float(y0))
        pairs.append(
            TrainingPair(
                field_input(live), np.ones(live.shape, bool), field_input(texture), shift, "inverted"
            )
        )
    return pairs


def test_training_learns_a_field_that_finds_the_truth_through_a_contrast_inversion() -> None:
    """A few dozen steps on inverted-contrast pairs: the held-out loss falls and the surface
    peaks at the true shift on held-out pairs far more often than the untrained network's."""
    rng = np.random.default_rng(0)
    pairs = _inverted_pairs(40, rng)
    initial = initial_weights(np.random.default_rng(1), hidden=8, channels=4, dilations=(1, 1, 1))
    weights, report = train_field(
        pairs[:30], pairs[30:], steps=20, batch=4, learning_rate=1e-2, initial=initial
    )
    assert isinstance(weights, FieldWeights) and weights.channels == 4
    assert report.steps == 20 and report.stopped_by is None
    assert report.initial_held_out_peak_at_truth <= 0.3, "the untrained field is fooled by the inversion"
    assert report.held_out_peak_at_truth >= 0.8
    assert report.held_out_peak_at_truth > report.initial_held_out_peak_at_truth
    from uasnav.vision.field_training import _network

    before_loss, _ = evaluate(_network(initial), pairs[30:])
    assert report.held_out_loss < 0.7 * before_loss


def test_training_pairs_from_a_world_carry_the_dense_methods_own_warp(tiny_world) -> None:
    """draw_pairs warps each flight frame with warp_live, the recogniser's own code."""
    from uasnav.vision.bench.sources import source_from_world

    source = source_from_world(tiny_world)
    pairs = draw_pairs(source, ["reference"], 3, np.random.default_rng(0), analysis_widths_px=(256,))
    assert len(pairs) == 3
    for pair in pairs:
        assert pair.tile.shape == (192, 256)
        assert pair.live.shape == pair.valid.shape and pair.valid.mean() > 0.8
        # The frame's centre lies on the tile at the true shift (the sample is inside its cell).
        centre_x = (pair.live.shape[1] - 1) / 2.0 + pair.shift_xy[0]
        centre_y = (pair.live.shape[0] - 1) / 2.0 + pair.shift_xy[1]
        assert 0.0 <= centre_x <= 255.0 and 0.0 <= centre_y <= 191.0
    # The map against itself: the orientation field peaks at every pair's true shift.
    assert orientation_peak_at_truth(pairs) == 1.0


def test_sigterm_during_training_writes_the_weights_so_far_and_exits_143(tiny_world, tmp_path) -> None:
    """The trainer stops between steps on SIGTERM: the weights and report so far are written,
    the exit is 128 + 15, and an existing output is never overwritten."""
    import json
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "field.npz"
    command = [
        sys.executable, "-m", "uasnav.vision.field_training", "--world", str(tiny_world.root),
        "--out", str(out), "--conditions-count", "1", "--frames", "4", "--tile-px", "640", "480",
        "--steps", "100000", "--batch", "1", "--threads", "1",
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 300.0
        assert process.stdout is not None
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "step 1 /" in line:
                break
        assert any("step 1 /" in line for line in lines), "".join(lines)
        process.send_signal(signal.SIGTERM)
        rest, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(10)
    assert process.returncode == 128 + signal.SIGTERM, "".join(lines) + rest
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["stopped_by"] == "SIGTERM" and 0 < report["steps"] < 100000, "".join(lines) + rest
    assert load_field_weights(str(out)).channels == 8
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode != 0 and "exists" in again.stderr + again.stdout


def test_saved_pairs_load_back_and_a_file_over_the_cap_is_refused_before_it_is_read(tmp_path) -> None:
    from uasnav.vision.field_training import load_pairs, make_pair, save_pairs

    tile = np.zeros((192, 256), np.uint8)
    tile[:, ::16] = 200  # stripes: compress well
    live = np.ascontiguousarray(tile[8:160, 10:210])
    pair = make_pair(live, np.ones(live.shape, bool), tile, (10.5, 8.0), "reference")
    path = tmp_path / "pairs.npz"
    save_pairs(path, [pair, pair])
    loaded = load_pairs(path)
    assert len(loaded) == 2 and loaded[1].shift_xy == (10.5, 8.0) and loaded[1].condition == "reference"
    np.testing.assert_array_equal(loaded[0].live, pair.live)
    assert loaded[0].tile_orientation is not None and loaded[0].tile_orientation.shape == (2, 192, 256)
    # Compressed, the file is small; what it decompresses to (about 220 KB) is what the cap weighs.
    assert path.stat().st_size < 20_000
    with pytest.raises(ConfigError, match="decompressed, over the 100000-byte cap"):
        load_pairs(path, max_bytes=100_000)
    (tmp_path / "not.npz").write_bytes(b"junk")
    with pytest.raises(ConfigError, match=r"not a \.npz"):
        load_pairs(tmp_path / "not.npz")


def test_weights_that_would_decompress_over_the_cap_are_refused_before_they_are_read(tmp_path) -> None:
    from uasnav.vision import learned_field

    path = tmp_path / "bomb.npz"
    # 64 MB of zeros compress to a few tens of KB: the file is small, what it holds is not.
    np.savez_compressed(path, w0=np.zeros((4096, 1, 64, 64), np.float32), b0=np.zeros(4096, np.float32))
    assert path.stat().st_size < learned_field.MAX_WEIGHTS_BYTES
    with pytest.raises(ConfigError, match="decompressed, over the 8388608-byte cap"):
        learned_field.load_field_weights(str(path))
