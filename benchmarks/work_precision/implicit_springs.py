"""Work-precision of the implicit tangential springs as an engine option (issue 13): the
short-time trajectory error against the resolved explicit step, and the cost in steps.

The study's scene (examples/study/stripes.toml) at N = 500, phi, T~_A, seed 1, warmed to
strain 2 with the default step (explicit springs, max_displacement 1e-2); from that one state,
strain STRAIN (default 0.2) is run with each setting below, and the RMS over particles of the
difference of the unwrapped positions (and of the angles) at the end is taken against the
reference: the explicit springs at max_displacement 2.5e-4, where the step sits at the
tangential springs' stability limit (resolved_friction.md). Settings: explicit at 1e-2 (the
default) and 1e-3; implicit (``interactions.frictional_contact.tangential_springs =
"implicit"``, the slip bound then off by construction) at 2e-2, 1e-2, 5e-3, 2.5e-3 and 1e-3.
The stiffness is automatic (its adaptation goes by time, not by step). Prints one JSON line
per setting (implicit_springs.jsonl); the statistics of long runs are slip_bound.py's.

    python benchmarks/work_precision/implicit_springs.py TORQUE PHI [STRAIN]
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from activesusp.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
IMPLICIT = "interactions.frictional_contact.tangential_springs='implicit'"
SETTINGS = [("explicit", 2.5e-4), ("explicit", 1e-2), ("explicit", 1e-3), ("implicit", 2e-2), ("implicit", 1e-2),
            ("implicit", 5e-3), ("implicit", 2.5e-3), ("implicit", 1e-3)]


def scene(torque, phi, md, springs):
    over = ["system.n=500", f"system.phi={phi}", "system.seed=1", f"interactions.active_torque.torque={torque}",
            f"run.max_displacement={md}"]
    return Scene.load(ROOT / "examples" / "study" / "stripes.toml").with_overrides(
        over + ([IMPLICIT] if springs == "implicit" else []))


def main(argv):
    torque, phi = float(argv[0]), float(argv[1])
    strain = float(argv[2]) if len(argv) > 2 else 0.2
    warm = scene(torque, phi, 1e-2, "explicit").build_simulation()
    warm.run(strain=2.0)
    start = warm.saved_state()
    ref = None
    for springs, md in SETTINGS:
        sim = scene(torque, phi, md, springs).build_simulation(state=start.copy())
        t0, s0 = time.process_time(), sim.steps_run
        sim.run(strain=2.0 + strain)
        cpu = time.process_time() - t0
        pos, ang = sim.state.unwrapped(), sim.state.angle.copy()
        if ref is None:
            ref = (pos, ang)
        err = float(np.sqrt(np.mean(np.sum((pos - ref[0]) ** 2, axis=1))))
        err_ang = float(np.sqrt(np.mean((ang - ref[1]) ** 2)))
        c = next(i for i in sim.interactions if i.name == "frictional_contact")
        print(json.dumps(dict(torque=torque, phi=phi, n=500, strain=strain, springs=springs, md=md,
                              steps_per_strain=(sim.steps_run - s0) / strain, cpu_s_per_strain=cpu / strain,
                              rms_position_error=err, rms_angle_error=err_ang, kn=c.kn,
                              compiled=sim.fast_path is not None and sim.fast_path.steps > 0)), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
