"""The ground of a condition: what its layout is, and how it is imaged (``render_ground``).

A :class:`~uasnav.perturbation.GroundCondition` says which layout a flight sees (the map's,
changed by ``change``, ``epoch_years`` later: ``uasnav.world.procedural.epochs``) and what images
it (``imagery``: the map programme's orthophoto, with its own lean and resolution, or the
flight's drone camera), on top of the season, sun and weather that
:func:`~uasnav.world.procedural.render.render_layout` renders. This module composes them: it
sits above both the renderer and the epochs, so that neither imports the other.
"""

from __future__ import annotations

import numpy as np

from uasnav.perturbation import GroundCondition
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, EpochModel
from uasnav.world.procedural.epochs import render_epoch
from uasnav.world.procedural.layout import Layout


def render_ground(
    layout: Layout,
    ground: GroundCondition,
    *,
    latitude_deg: float,
    longitude_deg: float,
    model: EpochModel = DEFAULT_EPOCH_MODEL,
) -> np.ndarray:
    """RGB uint8 [H, W, 3] of ``layout`` under ``ground`` at a site (deterministic).

    The layout changed by ``ground.change`` and ``ground.epoch_years`` later, rendered under the
    condition and imaged by ``ground.imagery`` (``epochs.epoch_scene``, ``acquisition``).
    """
    return render_epoch(layout, ground, latitude_deg=latitude_deg, longitude_deg=longitude_deg, model=model)


__all__ = ["render_ground"]
