"""The rolling shutter: rows read out at different moments of the image motion (geometric, pure)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uasnav.image_effects import (
    ImageMotion,
    apply_image_effects,
    apply_rolling_shutter,
    image_motion_from_rates,
)
from uasnav.image_effects.reference import apply_image_effects_reference
from uasnav.perturbation import DRONE_CAMERA, ImageEffects


def _vertical_line(width: int = 320, height: int = 240, col: int = 160) -> np.ndarray:
    image = np.zeros((height, width, 3), dtype=np.uint8)
    image[:, col - 1 : col + 2] = 255
    return image


def _line_column(image: np.ndarray, row: int) -> float:
    values = image[row, :, 0].astype(np.float64)
    return float((values * np.arange(values.size)).sum() / values.sum())


def test_a_sideways_motion_slants_a_vertical_line_by_the_readout_shift() -> None:
    # 8 px of motion to the right over the readout: the first row is read 4 px before the middle
    # (the scene still 4 px left of where it is then), the last 4 px after it.
    readout = ImageMotion(8.0, 0.0, 0.0, (159.5, 119.5))
    out = apply_rolling_shutter(_vertical_line(), readout)
    top, middle, bottom = _line_column(out, 0), _line_column(out, 120), _line_column(out, 239)
    assert middle == pytest.approx(160.0, abs=0.1)
    assert top == pytest.approx(160.0 - 4.0, abs=0.15)
    assert bottom == pytest.approx(160.0 + 4.0, abs=0.15)


def test_a_yaw_during_the_readout_bends_the_frame_about_its_centre() -> None:
    image = np.zeros((240, 320, 3), dtype=np.uint8)
    image[118:122, :] = 255  # a horizontal line through the centre
    readout = ImageMotion(0.0, 0.0, 0.02, (159.5, 119.5))
    out = apply_rolling_shutter(image, readout)
    middle = np.abs(out[100:140, 150:170].astype(int) - image[100:140, 150:170].astype(int))
    assert middle.max() <= 16, "the middle rows barely move"
    vertical = _vertical_line()
    bent = apply_rolling_shutter(vertical, readout)
    # Row 0 is read at tau = -0.5: the scene rotated by -0.01 rad there; its x moves by ~ dy * angle.
    expected_shift = -(0 - 119.5) * math.sin(-0.01)
    assert _line_column(bent, 0) == pytest.approx(160.0 - expected_shift, abs=0.2)


def test_no_motion_and_no_readout_change_nothing() -> None:
    image = _vertical_line()
    assert apply_rolling_shutter(image, ImageMotion(0.05, 0.0, 0.0, (159.5, 119.5))) is image
    rng = np.random.default_rng(0)
    effects = ImageEffects(rolling_shutter_s=0.03)
    moving = ImageMotion(10.0, 0.0, 0.0, (159.5, 119.5))
    assert np.array_equal(apply_image_effects(image, effects, rng), image), "no readout motion given"
    assert np.array_equal(apply_image_effects(image, ImageEffects(), rng, readout_motion=moving), image)
    fast = apply_image_effects(image, effects, np.random.default_rng(1), readout_motion=moving)
    slow = apply_image_effects_reference(image, effects, np.random.default_rng(1), readout_motion=moving)
    assert np.array_equal(fast, slow) and not np.array_equal(fast, image)


def test_the_drone_camera_reads_out_in_30_ms_and_a_5_m_s_cruise_skews_a_frame_by_a_pixel_or_two() -> None:
    assert DRONE_CAMERA.rolling_shutter_s == pytest.approx(0.03)
    focal_px = 320.0 / math.tan(math.radians(77.3 / 2))  # the default camera, 640 px wide
    motion = image_motion_from_rates(
        (0.0, 0.0, 0.0),
        focal_px,
        DRONE_CAMERA.rolling_shutter_s,
        velocity_cam_m_s=(0.0, 5.0, 0.0),
        depth_m=60.0,
    )
    assert 0.5 < motion.shift_px < 3.0
