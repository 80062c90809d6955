"""Work-precision of the implicit tangential springs as an engine option (issue 13): the
short-time trajectory error against the resolved explicit step, and the cost in steps.

The study's scene (examples/study/stripes.toml) at N = 500, phi, T~_A, seed 1, warmed to
strain 2 with the default step (explicit springs, max_displacement 1e-2); from that one state,
strain STRAIN (default 0.2) is run with each setting below, and the RMS over particles of the
difference of the unwrapped positions (and of the angles) at the end is taken against the
reference, the first setting, and against the tightest implicit run (1e-3: the implicit springs'
own convergence). The reference is the explicit springs at the fixed step dt = 5e-6, where the
sticking contacts' springs relax at lambda_t dt ~ 0.3-0.4 (resolved; lambda_t ~ 0.63 k_t,
resolved_friction.md); the runs of 2026-12-24 15:25-15:40 UTC took max_displacement 2.5e-4
instead, where the step sits at their stability limit (lambda_t dt ~ 2), and keep that column. Settings: explicit at 1e-2 (the
default), 1e-3 and the looser 2e-2 and 3e-2 (looser_bound.md); implicit (``interactions.frictional_contact.tangential_springs =
"implicit"``, the slip bound then off by construction) at 2e-2, 1e-2, 5e-3, 2.5e-3 and 1e-3.
The stiffness is automatic (its adaptation goes by time, not by step). Prints one JSON line
per setting (implicit_springs.jsonl); the statistics of long runs are slip_bound.py's.

    python benchmarks/work_precision/implicit_springs.py TORQUE PHI [STRAIN [study|demo]]
    python benchmarks/work_precision/implicit_springs.py --table   # implicit_springs.md's table

(``demo``: the demo's physics, the benchmarks' "full" scenes: lubrication and plain frictional
contact, mu = 1, instead of the study's dashpot.)
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from activesusp.scene import Scene, demo_scene_text

ROOT = Path(__file__).resolve().parents[2]
IMPLICIT = "interactions.frictional_contact.tangential_springs='implicit'"
#: (springs, max_displacement); a negative value is a fixed step run.dt = -value
SETTINGS = [("explicit", -5e-6), ("explicit", 2.5e-4), ("explicit", 1e-2), ("explicit", 1e-3), ("explicit", 2e-2),
            ("explicit", 3e-2), ("implicit", 2e-2), ("implicit", 1e-2),
            ("implicit", 5e-3), ("implicit", 2.5e-3), ("implicit", 1e-3)]


def scene(torque, phi, md, springs, which="study"):
    over = ["system.n=500", f"system.phi={phi}", "system.seed=1", f"interactions.active_torque.torque={torque}",
            f"run.max_displacement={md}" if md > 0 else f"run.dt={-md}"]
    base = (Scene.from_toml(demo_scene_text()) if which == "demo"
            else Scene.load(ROOT / "examples" / "study" / "stripes.toml"))
    return base.with_overrides(over + ([IMPLICIT] if springs == "implicit" else []))


def table():
    """The markdown table of implicit_springs.jsonl (the last run of each setting)."""
    rows = {}
    for line in open(Path(__file__).with_suffix(".jsonl")):
        if line.strip():
            d = json.loads(line)
            rows[(d.get("scene", "study"), d["phi"], d["torque"], d["springs"], d["md"])] = d
    print("| scene | phi | T~_A | springs | max_displacement | steps/strain | position error (a) | angle error "
          "| position error against implicit 1e-3 (a) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (sc, phi, torque, springs, md), d in rows.items():
        tight = d.get("rms_position_to_tightest_implicit")
        bound = f"{md:g}" if md > 0 else f"fixed dt {-md:g}"
        print(f"| {sc} | {phi:g} | {torque:g} | {springs} | {bound} | {d['steps_per_strain']:.0f} | "
              f"{d['rms_position_error']:.2g} | {d['rms_angle_error']:.2g} | "
              + ("-" if tight is None else f"{tight:.2g}") + " |")


def main(argv):
    if argv and argv[0] == "--table":
        return table()
    torque, phi = float(argv[0]), float(argv[1])
    strain = float(argv[2]) if len(argv) > 2 else 0.2
    which = argv[3] if len(argv) > 3 else "study"
    warm = scene(torque, phi, 1e-2, "explicit", which).build_simulation()
    warm.run(strain=2.0)
    start = warm.saved_state()
    out = []
    for springs, md in SETTINGS:
        sim = scene(torque, phi, md, springs, which).build_simulation(state=start.copy())
        t0, s0 = time.process_time(), sim.steps_run
        sim.run(strain=2.0 + strain)
        cpu = time.process_time() - t0
        c = next(i for i in sim.interactions if i.name == "frictional_contact")
        out.append((sim.state.unwrapped(), sim.state.angle.copy(), dict(
            scene=which, torque=torque, phi=phi, n=500, strain=strain, springs=springs, md=md,
            steps_per_strain=(sim.steps_run - s0) / strain, cpu_s_per_strain=cpu / strain, kn=c.kn,
            compiled=sim.fast_path is not None and sim.fast_path.steps > 0)))

    def rms(a, b):
        """RMS over particles of |a - b| (positions (N, 2) or angles (N,))."""
        d = (a - b).reshape(a.shape[0], -1)
        return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))

    ref, tight = out[0], out[-1]  # the reference (the first setting); the tightest implicit one
    for pos, ang, row in out:
        row.update(rms_position_error=rms(pos, ref[0]), rms_angle_error=rms(ang, ref[1]),
                   rms_position_to_tightest_implicit=rms(pos, tight[0]), rms_angle_to_tightest_implicit=rms(ang, tight[1]))
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
