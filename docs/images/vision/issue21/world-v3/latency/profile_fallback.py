"""Where a dense decision's time goes on changed ground: dense matching, fallback extraction, fallback matches."""
import sys, time
import numpy as np
from uasnav.vision.bench import BenchConfig, draw_samples, source_from_world
from uasnav.vision.bench.scoring import _priors
from uasnav.vision.recognizer import LandmarkRecognizer, preset
from uasnav.vision.threads import set_threads
from uasnav.world import load_world

set_threads(1)
world = load_world(sys.argv[1])
rec = LandmarkRecognizer.from_world(world, preset("dense"))
priors = BenchConfig(compass=True, altimeter=True)
for condition in sys.argv[2].split(","):
    source = source_from_world(world, [condition])
    samples = draw_samples(source.grid, condition, int(sys.argv[3]), np.random.default_rng(3), heading_free=False)
    mosaic = source.flight_mosaic(condition)
    rng = np.random.default_rng(4)
    for s in samples:
        frame = source.frame(s.east_m, s.north_m, s.heading_ned_rad, s.scale, condition, mosaic, rng)
        heading, gsd = _priors(priors, s, source.tile_gsd_m)
        c0 = time.thread_time()
        prepared, _ = rec.prepare(frame, heading_ned_rad=heading, gsd_m=gsd)
        c1 = time.thread_time()
        results = rec.match_candidates(prepared, s.candidates)
        r, reason, ev = rec.decide_with_evidence(results, heading_ned_rad=heading, gsd_m=gsd)
        c2 = time.thread_time()
        line = f"{condition:28s} {s.index:2d} dense prep {1e3*(c1-c0):5.0f} match {1e3*(c2-c1):5.0f} ms, {'ACC' if r else 'ref'} n={len(s.candidates)}"
        if r is None:
            feats, ffl = rec._features(prepared.dense.gray, heading)
            c3 = time.thread_time()
            from uasnav.vision.recognizer import PreparedFrame
            fb = PreparedFrame(feats, ffl, None, prepared.size_px, heading, gsd)
            t = []
            for k, lid in enumerate(s.candidates):
                a = time.thread_time()
                rec.match_one(feats, lid, features_from_live=ffl, chance=False)
                b = time.thread_time()
                if k < rec.config.chance_candidates:
                    ref = rec._reference(lid)
                    g = rec._geometry(feats.image_size_px[0])
                    rec._inliers(feats, ref.chance_features, g.replaced(min_scale=1e-3, max_scale=1e3))
                c = time.thread_time()
                t.append((b - a, c - b))
            fr = rec.match_candidates(fb, s.candidates)
            r2, reason2, ev2 = rec.decide_with_evidence(fr, heading_ned_rad=heading, gsd_m=gsd)
            lr = ev.likelihood_ratio if ev is not None else float('nan')
            line += (f" | fallback extract {1e3*(c3-c2):4.0f} ({len(feats)} kp) real {1e3*sum(x for x,_ in t):4.0f} mirror {1e3*sum(y for _,y in t):4.0f} ms"
                     f" -> {'ACC' if r2 else 'ref'}; dense LR {lr:.3g} post {ev.posterior if ev else float('nan'):.3f} reason: {reason[:60]}")
        print(line, flush=True)
