"""Years of change in the procedural block: the layout, and the ground, ``N`` years after the reference.

:func:`epoch_objects` turns the objects of a layout into those of a flight ``N`` years later;
:func:`epoch_layout` rasterises them (cached on the layout), so an epoch is an ordinary
:class:`~uasnav.world.procedural.layout.Layout` that any consumer of layouts (the ground renderer,
3D meshes, semantic maps) reads like the reference one. :func:`render_epoch` renders it under
its acquisition (``uasnav.world.procedural.acquisition``: another year's orthophoto, or the map
seen by a drone) and is what :func:`~uasnav.world.procedural.ground.render_ground` calls for
every ground (at epoch 0 with the map programme's own lean and resolution for an orthophoto,
nothing for a drone).

**How content changes.** Every lot has, for every kind of change, its own seeded Poisson
process in years: arrival times are unit-rate exponential sums divided by the rate
(:class:`~uasnav.world.procedural.epoch_model.ContentChangeModel`), so a higher rate brings the
same events earlier, and the events of years ``<= N`` are a prefix of those of any later epoch:
a lot changed by year 2 is still changed at year 4 (change accumulates). A lot's events apply
in time order to the lot as it then is (a pool cannot be filled in before it is built):

* renovations: a new roof covering (colour and shingle course phase), solar panels, a rear
  addition or sunroom, a shed built or removed, a pool built or filled in, a patio or deck
  rebuilt, the driveway resurfaced (another material) or widened with a parking pad, a fence
  built, replaced or removed, the garden redesigned (another lawn, new beds and shrubs, hedges);
* trees: every tree grows at its species' rate (times a per-tree vigour), is removed at a
  hazard per year, and young trees are planted in yards;
* construction: a vacant lot becomes a bare construction site and, ``construction_years``
  later, a house with its yard; rarely a house is torn down and rebuilt the same way; the
  demolition sites of the flight condition's own change are finished too;
* streets get asphalt repairs; parked cars turn over: another day, so every slot is refilled
  afresh and no car stands where the map's did (``cars.repark_offset_m``); the garden clutter
  (``clutter``) is drawn for the epoch's day;
* roofs are repaired in patches, courts resurfaced and re-marked.

Trees, cars and street patches are seeded by their own indices, lots by theirs, so the change
of one lot never depends on another's. Random streams: ``SeedSequence([seed, 1300, kind,
lot])`` and children of it per event.

Modules, in the order an epoch is made:

* ``events``: the random streams and each lot's Poisson process per kind of change, applied in
  time order (``arrival_times``, ``apply_lot_events``);
* ``lot_changes``: the kinds of change applied to a lot, one function each (``LOT_CHANGES``);
* ``changing_scene``: the object lists being changed, the per-lot look-ups and geometry the
  changes share (``ChangingScene``);
* ``trees_cars_streets``: tree growth and removal, parked-car turnover, street patches;
* ``textures``: the fine grain of surfaces and crowns renewed over the years;
* ``epoch``: the whole epoch: ``epoch_objects``, ``epoch_layout``, ``EpochScene``,
  ``epoch_scene``, ``render_epoch``.

The parameters are ``uasnav.world.procedural.epoch_model`` and another year's orthophoto is
``uasnav.world.procedural.acquisition``.
"""

from uasnav.world.procedural.epochs.epoch import (
    EpochScene,
    epoch_layout,
    epoch_objects,
    epoch_scene,
    render_epoch,
)
from uasnav.world.procedural.epochs.events import arrival_times

__all__ = ["EpochScene", "arrival_times", "epoch_layout", "epoch_objects", "epoch_scene", "render_epoch"]
