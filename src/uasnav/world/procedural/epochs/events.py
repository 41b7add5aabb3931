"""When lots change: each lot's seeded Poisson process per kind of change, applied in time order.

Every lot has, for every kind of change (``lot_changes.LOT_CHANGES``), its own Poisson process in
years: arrival times are unit-rate exponential sums divided by the rate
(:class:`~uasnav.world.procedural.epoch_model.ContentChangeModel`), so a higher rate brings the
same events earlier, and the events of years ``<= N`` are a prefix of those of any later epoch.
A lot's events apply in time order to the lot as it then is; a construction started is
finished ``construction_years`` later by an event of its own.

Random streams: ``SeedSequence([seed, 1300, kind, lot])`` for a lot's arrivals, and a child
``[..., k + 1]`` per event; trees, cars and streets use their own stream numbers
(``trees_cars_streets``), so the change of one lot never depends on another's.
"""

from __future__ import annotations

import heapq

import numpy as np

from uasnav.world.procedural.epoch_model import ContentChangeModel
from uasnav.world.procedural.epochs.changing_scene import ChangingScene
from uasnav.world.procedural.epochs.lot_changes import LOT_CHANGES, STARTS_BUILDING, clear_lot, finish_house

EPOCH_STREAM = 1300  # root of the epoch random streams (other modules use small numbers)
_HORIZON_YEARS = 16.0  # events are drawn up to here: beyond the longest epoch (15 years)


def epoch_rng(seed: int, *keys: int) -> np.random.Generator:
    """The random stream ``keys`` of a layout seed (``SeedSequence([seed, 1300, *keys])``)."""
    return np.random.default_rng(np.random.SeedSequence([seed, EPOCH_STREAM, *keys]))


def arrival_times(
    rng: np.random.Generator, rate_per_year: float, horizon_years: float = _HORIZON_YEARS
) -> list[float]:
    """Event times (years) of a Poisson process of ``rate_per_year`` up to the horizon.

    Unit-rate arrivals scaled by the rate: the same ``rng`` state gives the same events, earlier
    for a higher rate, so calibrating a rate moves events instead of reshuffling them.
    """
    if rate_per_year <= 0.0:
        return []
    times: list[float] = []
    unit = 0.0
    while True:
        unit += float(rng.exponential(1.0))
        t = unit / rate_per_year
        if t > horizon_years:
            return times
        times.append(t)


_FINISH = 20  # stream of the "house finished" events
_FINISH_SITE = 21  # a site left by the flight condition's own change (ChangeSpec) being finished


def apply_lot_events(scene: ChangingScene, years: int, content: ContentChangeModel) -> int:
    """Apply every lot event up to year ``years`` in time order; returns how many applied."""
    queue: list[tuple[float, int, int, int]] = []  # (time, lot, kind, k)
    for lot in list(scene.lots):
        for kind, rate_name, _handler in LOT_CHANGES:
            rng = epoch_rng(scene.seed, kind, lot.index)
            for k, t in enumerate(arrival_times(rng, content.rate(getattr(content, rate_name)))):
                if t <= years:
                    queue.append((t, lot.index, kind, k))
        if lot.index in scene.sites:
            t_done = (
                float(epoch_rng(scene.seed, _FINISH_SITE, lot.index).uniform(0.2, 1.0))
                * content.construction_years
            )
            if t_done <= years:
                queue.append((t_done, lot.index, _FINISH_SITE, -1))
    heapq.heapify(queue)
    handlers = {kind: handler for kind, _, handler in LOT_CHANGES}
    lot_by_index = {lot.index: i for i, lot in enumerate(scene.lots)}
    applied = 0
    while queue:
        t, lot_index, kind, k = heapq.heappop(queue)
        lot = scene.lots[lot_by_index[lot_index]]
        rng = epoch_rng(scene.seed, kind, lot_index, k + 1)
        if kind == _FINISH_SITE:
            # The flight condition's own demolition: cleared, then built on like any site.
            clear_lot(scene, lot, scene.sites[lot_index])
            finish_house(scene, lot, rng, t)
        elif kind == _FINISH:
            finish_house(scene, lot, rng, t)
        elif handlers[kind](scene, lot, rng, t) is not False and kind in STARTS_BUILDING:
            done = t + content.construction_years * float(rng.uniform(0.7, 1.3))
            if done <= years:
                heapq.heappush(queue, (done, lot_index, _FINISH, 1000 + k))
        applied += 1
    return applied
