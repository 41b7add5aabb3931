"""The vision benchmark now lives in :mod:`uasnav.vision.bench` (sources, sampling, scoring,
report); this module keeps the former import path working."""

from __future__ import annotations

from uasnav.vision.bench import *  # noqa: F403
from uasnav.vision.bench import __all__  # noqa: F401
