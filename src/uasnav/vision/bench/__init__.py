"""The vision benchmark (``uasnav bench vision``), one module per step.

``sources`` (what frames are rendered from: a world's conditions, real mosaics of other dates,
or a pluggable renderer), ``sampling`` (seeded poses and transits), ``scoring`` (recognisers over
frames: single decisions and fused transits) and ``report`` (summaries, aims, tables, plots).
"""

from __future__ import annotations

from uasnav.vision.bench.report import (
    Summary,
    gap_table,
    markdown_table,
    summarise,
    summarise_sequences,
    write_report,
    write_sequence_report,
)
from uasnav.vision.bench.sampling import Sample, Transit, draw_samples, draw_transits
from uasnav.vision.bench.scoring import (
    BenchConfig,
    SampleOutcome,
    SequenceOutcome,
    derive_cascade,
    run_benchmark,
    run_sequences,
)
from uasnav.vision.bench.sources import (
    SAME_DATE,
    BenchSource,
    date_from_name,
    source_from_mosaic_pair,
    source_from_mosaics,
    source_from_world,
    source_from_world_mosaics,
)

__all__ = [
    "SAME_DATE",
    "BenchConfig",
    "BenchSource",
    "Sample",
    "SampleOutcome",
    "SequenceOutcome",
    "Summary",
    "Transit",
    "date_from_name",
    "derive_cascade",
    "draw_samples",
    "draw_transits",
    "gap_table",
    "markdown_table",
    "run_benchmark",
    "run_sequences",
    "source_from_mosaic_pair",
    "source_from_mosaics",
    "source_from_world",
    "source_from_world_mosaics",
    "summarise",
    "summarise_sequences",
    "write_report",
    "write_sequence_report",
]
