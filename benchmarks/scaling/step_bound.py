"""What bounds the adaptive step of the full model (issue 13): per step, the fastest particle
speed |Delta_U| against the fastest contact slip speed (the two terms of the step's speed, with
the affine ||L|| a_max added to both), over a window after a warm-up.

    python benchmarks/scaling/step_bound.py TORQUE PHI N      e.g.  20 0.5 500

Runs on the generic step (the same dt as the compiled one: the trajectories agree to round-off)
so that the speed terms can be recorded.
"""

import sys

import numpy as np

from activesusp.integrate import translation_speed
from activesusp.scene import Scene


def main():
    torque, phi, n = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    sc = Scene.from_dict({"system": {"n": n, "phi": phi, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
                          "interactions": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0},
                                           "active_torque": {"torque": torque}}, "run": {"strain": 1}})
    sim = sc.build_simulation()
    sim.run(strain=0.5)
    sim.fast_path = None
    stepper, rec, orig = sim.stepper, [], sim.stepper._speed

    def speed(ctx, delta):
        rec.append((translation_speed(delta), max(i.max_slip_speed(ctx, delta) for i in sim.interactions)))
        return orig(ctx, delta)

    stepper._speed = speed
    k0, g0 = sim.steps_run, sim.state.strain
    sim.run(strain=0.55)
    r = np.array(rec)
    k = sim.steps_run - k0
    print(f"T~_A={torque:g} phi={phi:g} N={n}: {k / (sim.state.strain - g0):.0f} steps/strain; median "
          f"|Delta_U|max {np.median(r[:, 0]):.3g}, slip max {np.median(r[:, 1]):.3g}; the slip bounds "
          f"{np.mean(r[:, 1] > r[:, 0]):.0%} of the speed evaluations")


if __name__ == "__main__":
    main()
