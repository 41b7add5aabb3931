"""Per-frame evidence of every fused transit that fails (uasnav bench vision --sequence 5): what the fusion was given."""
import math, sys
import numpy as np
from uasnav.vision.bench import BenchConfig
from uasnav.vision.bench import scoring
from uasnav.vision.bench.sources import source_from_world
from uasnav.world import load_world

world = load_world(sys.argv[1])
conds = tuple(sys.argv[2].split(","))
seed = int(sys.argv[3])
source = source_from_world(world, conds)
orig = scoring._score_transit
log = []

def wrapped(backend, recognizer, fused, frames, transit, config, source):
    rows = []
    real_verify = recognizer.verify_with_evidence
    def verify(prepared, candidates):
        out = real_verify(prepared, candidates)
        rows.append(out)
        return out
    recognizer.verify_with_evidence = verify
    real_step = fused.step
    steps = []
    def step(*a, **k):
        d = real_step(*a, **k)
        steps.append(d)
        return d
    fused.step = step
    try:
        outcome = orig(backend, recognizer, fused, frames, transit, config, source)
    finally:
        del recognizer.verify_with_evidence
    if not outcome.fused_correct:
        print(f"{backend} {transit.condition} #{transit.index} truth {transit.landmark_id} -> {outcome.fused_id or '-'} p={outcome.fused_probability:.3f}")
        for s, (rec, reason, results, ev), d in zip(transit.frames, rows, steps):
            if ev is not None:
                lm = source.grid.landmark(ev.best.landmark_id)
                pe, pn = lm.center_east_m + ev.best.offset_east_m, lm.center_north_m + ev.best.offset_north_m
                err = math.hypot(pe - s.east_m, pn - s.north_m)
                kind = "dense" if math.isfinite(ev.best.score) else "features"
                print(f"   frame: {'ACC' if rec else 'ref'} {kind:8s} {ev.best.landmark_id} LR {ev.likelihood_ratio:9.3g} post {ev.posterior:.3f} placement err {err:6.2f} m | belief p {d.probability:.3f} | {reason[:110]}")
            else:
                print(f"   frame: no evidence | belief p {d.probability:.3f} | {reason[:110]}")
    return outcome

scoring._score_transit = wrapped
config = BenchConfig(backends=("dense",), conditions=conds, samples=8, compass=True, altimeter=True, relocalise_every=0, threads=1, sequence=5, seed=seed)
outcomes, _ = scoring.run_sequences(source, config)
print(f"seed {seed}: {sum(o.fused_correct for o in outcomes)}/{len(outcomes)}")
