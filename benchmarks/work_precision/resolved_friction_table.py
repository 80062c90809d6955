"""The tables of benchmarks/work_precision/resolved_friction.md: the explicit step (slip_bound.py
rows) and the implicit tangential springs (implicit_tangential.py rows) side by side, per
(phi, T~_A, method, max_displacement) the mean over seeds of steps/strain, eta, eta_rot and Z
with their errors (slip_bound_table.combine: the standard error over seeds, or the in-run
block errors' rms / sqrt(n) where larger), and, with ``--seeds``, every run.

    python benchmarks/work_precision/resolved_friction_table.py [--seeds]

Reads resolved_friction.jsonl (explicit, new bounds), the study-scene rows of looser_bound.jsonl
and slip_bound_p07.jsonl (explicit, 1e-2 to 2.5e-3, the same script and window),
resolved_friction_implicit.jsonl (the implicit_tangential.py probe, a 20 or 30-strain window after
the warm-up) and implicit_springs_stats.jsonl (slip_bound.py with the engine option
interactions.frictional_contact.tangential_springs='implicit', "implicit (engine)", and the
explicit rows it adds).
"""

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from slip_bound_table import combine

HERE = Path(__file__).resolve().parent


def rows():
    out = []
    for name in ("resolved_friction.jsonl", "looser_bound.jsonl", "slip_bound_p07.jsonl", "implicit_springs_stats.jsonl"):
        p = HERE / name
        if not p.is_file():
            continue
        for line in open(p):
            if not line.strip():
                continue
            d = json.loads(line)
            if any("tangential_springs='implicit'" in o for o in d.get("overrides") or ()):
                out.append(dict(d, method="implicit (engine)"))  # the engine option (implicit_springs_stats.jsonl)
                continue
            if d.get("scene", "study") != "study" or d.get("overrides") or d.get("slip_bound", "on") != "on":
                continue
            if "eta_rot" not in d:
                continue
            out.append(dict(d, method="explicit"))
    for line in open(HERE / "resolved_friction_implicit.jsonl"):
        if line.strip():
            d = json.loads(line)
            out.append(dict(d, method=d["mode"]))
    return out


def main(argv):
    groups = defaultdict(dict)
    for r in rows():
        groups[(r["phi"], r["torque"], r["method"], r["md"])][r["seed"]] = r  # a later run of a seed replaces an earlier one
    print("| phi | T~_A | method | max_displacement | seeds | steps/strain | solves/step | eta | eta_rot | Z |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (phi, torque, method, md), by_seed in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2] != "explicit", kv[0][2], -kv[0][3])):
        rs = [by_seed[s] for s in sorted(by_seed)]
        sps = np.mean([r["steps_per_strain"] for r in rs])
        solves = 2.0 * (1.0 + np.mean([r.get("extra_solves_per_step", 0.0) for r in rs]))
        cells = []
        for q in ("eta", "eta_rot", "Z"):
            v, e = combine([r[q] for r in rs], [r[q + "_err"] for r in rs])
            cells.append(f"{v:.4g} +- {e:.2g}")
        print(f"| {phi:g} | {torque:g} | {method} | {md:g} | {','.join(str(r['seed']) for r in rs)} | {sps:.0f} | {solves:.1f} | "
              + " | ".join(cells) + " |")
    if "--seeds" in argv:
        print()
        print("| phi | T~_A | method | max_displacement | seed | steps/strain | eta | eta_rot | Z |")
        print("|---|---|---|---|---|---|---|---|---|")
        for (phi, torque, method, md), by_seed in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2] != "explicit", kv[0][2], -kv[0][3])):
            for s in sorted(by_seed):
                r = by_seed[s]
                print(f"| {phi:g} | {torque:g} | {method} | {md:g} | {s} | {r['steps_per_strain']:.0f} | {r['eta']:.3f} +- {r['eta_err']:.3f} | "
                      f"{r['eta_rot']:.3f} +- {r['eta_rot_err']:.3f} | {r['Z']:.3f} +- {r['Z_err']:.3f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
