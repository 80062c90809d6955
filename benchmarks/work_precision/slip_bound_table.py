"""The table of benchmarks/work_precision/slip_bound.md from the JSON lines of slip_bound.py:
per (phi, T~_A, slip bound, max_displacement) the mean over seeds of steps/strain, eta and Z,
with the standard error over seeds (and the in-run block errors' rms / sqrt(n) where larger).

    python benchmarks/work_precision/slip_bound_table.py benchmarks/work_precision/slip_bound.jsonl
"""

import json
import math
import sys
from collections import defaultdict

import numpy as np


def combine(vals, errs):
    v, e = np.array(vals), np.array(errs)
    if v.size == 1:
        return float(v[0]), float(e[0])
    return float(v.mean()), max(float(v.std(ddof=1) / math.sqrt(v.size)), float(np.sqrt(np.mean(e ** 2)) / math.sqrt(v.size)))


def main(path):
    groups = defaultdict(list)
    for line in open(path):
        if line.strip():
            d = json.loads(line)
            bound = d.get("slip_bound", {"default": "on", "noslip": "off"}.get(d.get("mode")))
            groups[(d["phi"], d["torque"], bound, d["md"])].append(d)
    print("| phi | T~_A | slip bound | max_displacement | seeds | steps/strain | eta | Z |")
    print("|---|---|---|---|---|---|---|---|")
    for (phi, t, b, md), rows in sorted(groups.items()):
        sps = np.mean([r["steps_per_strain"] for r in rows])
        eta = combine([r["eta"] for r in rows], [r["eta_err"] for r in rows])
        z = combine([r["Z"] for r in rows], [r["Z_err"] for r in rows])
        print(f"| {phi:g} | {t:g} | {b} | {md:g} | {','.join(str(r['seed']) for r in rows)} | {sps:.0f} | "
              f"{eta[0]:.3f} +- {eta[1]:.3f} | {z[0]:.3f} +- {z[1]:.3f} |")


if __name__ == "__main__":
    main(sys.argv[1])
