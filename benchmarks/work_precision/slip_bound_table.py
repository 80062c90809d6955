"""The tables of benchmarks/work_precision/slip_bound.md and looser_bound.md from the JSON lines
of slip_bound.py: per (scene, phi, T~_A, slip bound, max_displacement) the mean over seeds of
steps/strain, eta, eta_rot (where recorded) and Z, with the standard error over seeds (and the
in-run block errors' rms / sqrt(n) where larger).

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
            scene = " ".join([d.get("scene", "study"), *d.get("overrides", [])])
            groups[(scene, d["phi"], d["torque"], bound, d["md"])].append(d)
    print("| scene | phi | T~_A | slip bound | max_displacement | seeds | steps/strain | eta | eta_rot | Z |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (scene, phi, t, b, md), rows in sorted(groups.items()):
        sps = np.mean([r["steps_per_strain"] for r in rows])
        eta = combine([r["eta"] for r in rows], [r["eta_err"] for r in rows])
        z = combine([r["Z"] for r in rows], [r["Z_err"] for r in rows])
        rot = "-"
        if all("eta_rot" in r for r in rows):
            er = combine([r["eta_rot"] for r in rows], [r["eta_rot_err"] for r in rows])
            rot = f"{er[0]:.4f} +- {er[1]:.4f}"
        print(f"| {scene} | {phi:g} | {t:g} | {b} | {md:g} | {','.join(str(r['seed']) for r in rows)} | {sps:.0f} | "
              f"{eta[0]:.3f} +- {eta[1]:.3f} | {rot} | {z[0]:.4f} +- {z[1]:.4f} |")


if __name__ == "__main__":
    main(sys.argv[1])
