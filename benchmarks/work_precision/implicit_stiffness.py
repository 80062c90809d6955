"""The automatic stiffness along a run with the implicit tangential springs (issue 13;
implicit_springs.md, section 4): the benchmarks' "full" scene (benchmarks/scaling/full_model.py:
the demo's physics, seed 1) at N, PHI, T~_A 20, run to STRAIN with max_displacement MD and the
tangential springs SPRINGS (explicit|implicit), printing every EVERY strain the steps per strain,
the predictions rejected (the compiled loop's retries), k_n, k_t, the largest overlap and stretch
and Z at that moment.

    python benchmarks/work_precision/implicit_stiffness.py N MD SPRINGS STRAIN PHI [EVERY]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scaling"))
import full_model as FM  # noqa: E402


def main(argv):
    n, md, springs, strain, phi = int(argv[0]), float(argv[1]), argv[2], float(argv[3]), float(argv[4])
    every = float(argv[5]) if len(argv) > 5 else 1.0
    FM.RUN.clear()
    FM.RUN.update(max_displacement=md)
    inter = FM.FULL
    ci = {**inter, "frictional_contact": {**inter["frictional_contact"],
                                          **({"tangential_springs": "implicit"} if springs == "implicit" else {})}}
    sim = FM.build(ci, n, phi, 20.0)
    print(f"# N={n} phi={phi} T~_A=20 max_displacement={md} springs={springs} (the demo's physics)")
    k = 0
    while sim.state.strain < strain - 1e-9:
        k += 1
        s0, r0 = sim.steps_run, sim.fast_path.retries
        sim.run(strain=every * k)
        c = next(i for i in sim.interactions if i.name == "frictional_contact")
        lg = c.log(sim.context())
        print(f"strain {sim.state.strain:.2f}  steps/strain {(sim.steps_run - s0) / every:.0f}  retries "
              f"{sim.fast_path.retries - r0}  kn {c.kn:.3g}  kt {c.kt:.3g}  max overlap {lg['max_overlap']:.2g}  "
              f"max stretch {lg['max_stretch']:.2g}  Z {lg['Z']:.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
