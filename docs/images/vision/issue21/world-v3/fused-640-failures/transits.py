"""Per-transit outcome of `uasnav bench vision --sequence` runs: correct, or why not (sequences.csv)."""
import csv, math, sys
from collections import Counter, defaultdict

SPACING = (40.0, 30.0)  # the default world's grid spacing (m)
rows = defaultdict(list)
for path in sys.argv[1:]:
    for r in csv.DictReader(open(path)):
        r["file"] = path
        rows[r["backend"]].append(r)
for backend, items in rows.items():
    reasons = Counter()
    for r in items:
        err = float(r["fused_position_error_m"])
        if r["fused_correct"] == "True":
            continue
        if r["fused_id"]:
            kind = "cell edge" if err <= 0.25 * min(SPACING) else "wrong place"
        elif int(r["frames_recognised"]) == 0:
            kind = "no frame accepted, fused refused"
        else:
            kind = f"fused refused with {r['frames_recognised']} frame(s) accepted"
        reasons[kind] += 1
        print(f"  {backend:17s} {r['file'].split('/')[-2]:22s} {r['condition']:28s} #{r['index']:>2s} {r['landmark_id']:6s} -> {r['fused_id'] or '-':6s} "
              f"p={float(r['fused_probability']):.3f} frames accepted {r['frames_recognised']}/{r['frames']} err {err:.2f} m: {kind}")
    n = len(items)
    k = sum(r["fused_correct"] == "True" for r in items)
    # Wilson 95 % interval
    z = 1.96; p = k / n; d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d; h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    print(f"{backend}: {k}/{n} = {100 * p:.1f} % fused correct (Wilson 95 % {100 * (c - h):.1f}-{100 * (c + h):.1f} %); failures {dict(reasons)}")
