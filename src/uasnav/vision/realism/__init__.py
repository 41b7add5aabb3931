"""The realism benchmark: is the simulator's appearance gap as hard as the real one? (``uasnav bench realism``)

The measure (issue 13): the **median number of RANSAC-verified inliers** between a reference
tile and a flight frame over the same place, as a **ratio** to the same median when the flight
sees the reference's own imagery (pose jitter only). It says what fraction of the matchable
evidence survives a change, whatever the matcher's absolute counts.

* **Synthetic** rows: for every matcher, condition (season, time, weather; ``reference`` for the
  rows that calibrate years alone) and epoch ``N`` (``<condition>+<N>y``), frames are exact nadir
  views of that condition's ground (``Mosaic.view``) with the condition's image effects, at
  seeded poses around seeded landmarks, matched against the landmark's reference tile (epoch
  0). The baseline is ``reference`` at epoch 0 (the tile's own imagery, resampled).
* **Real** rows: co-registered mosaics of one place at several dates (``--real REF.tif B.tif
  ...``, years from the dates in the names or ``--years``): tiles cut from the reference date on a
  lattice over the common area, frames cut from the other date at the same seeded poses. Every
  ordered pair of dates is a row with ``--all-pairs``, so each year gap is measured over several
  pairings and the spread shows what is the gap and what is a particular pair of dates.

**Equal pixel counts.** Both kinds are measured with tiles and frames of the same pixel size
(by default the world's matching tile, 640 x 480 px) at each imagery's native ground sample
distance: 0.15 m/px for the synthetic world, 5 m/px for the shared NAIP mosaics (3.2 km x
2.4 km tiles). Nothing is resampled to a common GSD: blurring the world to 5 m/px would erase its
houses, and magnifying 5 m pixels 33 times leaves nothing to match. Pose jitter is a fraction of
the footprint (offset, heading, scale), so it means the same at both scales. The ratio is not
fully scale-free: learned detectors with a keypoint budget give other ratios at other pixel
counts (docs/realism.md measures it); equal pixel counts and equal budgets compare like with
like.

Each matcher: a :class:`~uasnav.vision.realism.matchers.MatcherSpec` (the vision package's
``FeatureConfig``, ``MatchConfig`` and ``GeometryConfig``): ``sift`` (full-resolution RootSIFT, 2000 keypoints) and ``xfeat`` (XFeat,
1000 keypoints), or any recogniser preset of ``uasnav.vision.recognizer.PRESETS`` by name
(its features, matching and RANSAC, without the decision rule). The **chance level** (median
inliers against a mirrored frame, which no similarity can align) is reported with each baseline:
ratios near it mean the matcher finds nothing.

Modules: ``config`` (``RealismConfig``: what is measured), ``matchers`` (the matchers, their
inlier counts and chance level), ``measure`` (poses, frames, the synthetic and real rows),
``rows`` (rows, verdicts, real summary and trend), ``report`` (``result.json``, table, plot),
``run`` (``run_realism``: all of it, interruptible) and ``cli`` (``uasnav bench realism``).
"""

from uasnav.vision.realism.config import DEFAULT_EPOCHS, TOLERANCE, RealismConfig
from uasnav.vision.realism.matchers import MATCHERS, MatcherSpec, matcher_spec
from uasnav.vision.realism.measure import (
    Pose,
    draw_poses,
    iter_real_rows,
    iter_synthetic_rows,
    real_rows,
    synthetic_rows,
)
from uasnav.vision.realism.report import markdown_table, plot_ratios, write_report
from uasnav.vision.realism.rows import (
    RealismResult,
    RealismRow,
    Verdict,
    chance_ratios,
    real_summary,
    real_trend,
    verdicts,
)
from uasnav.vision.realism.run import run_realism

__all__ = [
    "DEFAULT_EPOCHS",
    "MATCHERS",
    "TOLERANCE",
    "MatcherSpec",
    "Pose",
    "RealismConfig",
    "RealismResult",
    "RealismRow",
    "Verdict",
    "chance_ratios",
    "draw_poses",
    "iter_real_rows",
    "iter_synthetic_rows",
    "markdown_table",
    "matcher_spec",
    "plot_ratios",
    "real_rows",
    "real_summary",
    "real_trend",
    "run_realism",
    "synthetic_rows",
    "verdicts",
    "write_report",
]
