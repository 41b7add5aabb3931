"""An epoch as a whole: its objects, its layout, its scene (layout, ground, acquisition) and its render.

:func:`epoch_objects` applies the years' lot events (``events``, ``lot_changes``), street
patches, tree growth and car turnover (``trees_cars_streets``); :func:`epoch_layout` rasterises
them with weathered textures (``textures``), cached on the layout; :func:`epoch_scene` adds the
acquisition's sun and the ground left to render; :func:`render_epoch` renders it under the
acquisition (``uasnav.world.procedural.acquisition``).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from uasnav.perturbation import ChangeSpec, GroundCondition, SunSpec
from uasnav.world.procedural.acquisition import (
    Acquisition,
    acquisition_sun,
    apply_acquisition,
    draw_acquisition,
)
from uasnav.world.procedural.clutter import draw_clutter
from uasnav.world.procedural.epoch_model import DEFAULT_EPOCH_MODEL, EpochModel
from uasnav.world.procedural.epochs.changing_scene import ChangingScene
from uasnav.world.procedural.epochs.events import EPOCH_STREAM, apply_lot_events, epoch_rng
from uasnav.world.procedural.epochs.textures import decorrelated, weather_surfaces
from uasnav.world.procedural.epochs.trees_cars_streets import (
    grown_hedges,
    grown_trees,
    patch_streets,
    turned_over_cars,
)
from uasnav.world.procedural.layout import Layout, rasterize
from uasnav.world.procedural.objects import LayoutObjects
from uasnav.world.procedural.render import render_layout
from uasnav.world.procedural.spec import LayoutSpec
from uasnav.world.sun import SunPosition

LOGGER = logging.getLogger(__name__)
#: The day of an epoch ``N`` years on is ``EPOCH_DAY + N`` (``clutter.draw_clutter``).
EPOCH_DAY = 10_000


def epoch_objects(
    spec: LayoutSpec,
    objects: LayoutObjects,
    years: int,
    model: EpochModel = DEFAULT_EPOCH_MODEL,
) -> LayoutObjects:
    """The objects of a layout ``years`` later (seeded by ``spec.seed``; see the package docstring)."""
    if years <= 0:
        return objects
    content = model.content
    scene = ChangingScene(spec, objects, spec.seed)
    applied = apply_lot_events(scene, years, content)
    patch_streets(scene, years, content)
    grown_hedges(scene, years, content)
    trees = grown_trees(scene, years, content)
    cars = turned_over_cars(scene, years, content, model.day.cars_moved_fraction)
    changed = scene.objects(trees, cars)
    # Another day: the clutter of yards, curbs and roofs drawn afresh for it.
    changed = dataclasses.replace(
        changed, clutter=draw_clutter(spec.seed, changed, EPOCH_DAY + years, float(years), model.day)
    )
    LOGGER.debug(
        "epoch +%dy of seed %d: %d lot events; %d -> %d buildings, %d -> %d trees, %d sites",
        years,
        spec.seed,
        applied,
        len(objects.buildings),
        len(changed.buildings),
        len(objects.trees),
        len(changed.trees),
        len(changed.construction_sites),
    )
    return changed


def epoch_layout(layout: Layout, years: int, model: EpochModel = DEFAULT_EPOCH_MODEL) -> Layout:
    """``layout`` ``years`` later, rasterised (cached on ``layout``: one epoch at a time).

    The lawns are mown anew for every epoch; everything else that is not changed keeps its
    look (crown outlines, shingle courses, ground texture).
    """
    if years <= 0:
        return layout
    key = f"epoch:{years}:{model.key()}"
    cache = layout._cache
    if key not in cache:
        # Memory, not speed, is the limit: one epoch at a time, and the epoch is what renders
        # from now on, so this layout's own render caches go too (as ``Layout.changed`` does).
        for old in [k for k in cache if k not in ("noise", "semantic") and not k.startswith("changed:")]:
            del cache[old]
        objects = epoch_objects(layout.spec, layout.objects, years, model)
        mowing = int(np.random.SeedSequence([layout.spec.seed, EPOCH_STREAM, 60, years]).generate_state(1)[0])
        ground_noise, clump = layout._noise()
        content = model.content
        rng = epoch_rng(layout.spec.seed, 70, years)
        crowns = decorrelated(clump, math.exp(-years / content.crown_texture_years), 0.8 / layout.gsd_m, rng)
        epoch = rasterize(layout.spec, objects, noise=(ground_noise, crowns), mowing_seed=mowing)
        del crowns
        weather_surfaces(epoch, years, content, rng, ground_noise)
        epoch.epoch_years = years
        cache[key] = epoch
    return cache[key]  # type: ignore[no-any-return]


@dataclasses.dataclass(frozen=True)
class EpochScene:
    """What an epoch is made of: its scene, the same ground as of today's rules, its acquisition.

    ``layout``: the layout ``epoch_years`` later (change and epoch applied); ``ground``: the
    condition at the acquisition's sun, with no change and no epoch left to apply (render it with
    ``render_ground(layout, ground, ...)``); ``acquisition``: how the orthophoto images it
    (:func:`~uasnav.world.procedural.acquisition.apply_acquisition`). A 3D scene takes ``layout``
    (and ``ground`` for the light) and leaves the acquisition out: lean, misregistration and
    camera response are an orthophoto's, its own camera makes the view.
    """

    layout: Layout
    ground: GroundCondition
    acquisition: Acquisition
    sun: SunPosition


def epoch_scene(
    layout: Layout, ground: GroundCondition, *, latitude_deg: float, model: EpochModel = DEFAULT_EPOCH_MODEL
) -> EpochScene:
    """The :class:`EpochScene` of ``ground`` (any ``epoch_years``; 0 gives today's flight layout)."""
    years = ground.epoch_years
    lay = epoch_layout(layout.changed(ground.change), years, model)
    acquisition = draw_acquisition(
        layout.spec.seed, years, model.acquisition, imagery=ground.imagery, basemap=model.basemap
    )
    sun = acquisition_sun(ground.sun, acquisition, latitude_deg=latitude_deg)
    if years > 0:
        # The same ground at the acquisition's sun, with the change and the epoch already in ``lay``.
        ground = ground.replaced(
            sun=SunSpec(
                elevation_deg=round(sun.elevation_deg, 6), azimuth_deg=round(sun.azimuth_deg, 6) % 360.0
            ),
            change=ChangeSpec(),
            epoch_years=0,
        )
    return EpochScene(lay, ground, acquisition, sun)


def render_epoch(
    layout: Layout,
    ground: GroundCondition,
    *,
    latitude_deg: float,
    longitude_deg: float,
    model: EpochModel = DEFAULT_EPOCH_MODEL,
) -> np.ndarray:
    """RGB uint8 [H, W, 3] of ``ground`` (any epoch): the epoch's layout under its acquisition.

    This is what :func:`~uasnav.world.procedural.ground.render_ground` renders for every ground:
    at epoch 0 the changed layout, under the map programme's own lean and resolution for an
    orthophoto and as it is for a drone.
    """
    scene = epoch_scene(layout, ground, latitude_deg=latitude_deg, model=model)
    image = render_layout(
        scene.layout, scene.ground, latitude_deg=latitude_deg, longitude_deg=longitude_deg, model=model
    )
    return apply_acquisition(image, scene.layout, scene.acquisition, scene.sun)
