"""Statistics with and without the slip bound (issue 13: fewer steps at the study's torques
and densities, at the accuracy the work-precision study fixed).

One run: the study's scene (examples/study/stripes.toml: lubrication, the study's contact
model, mu = 1, the automatic stiffness) at N = 500 and the given phi, T~_A, seed and
run.max_displacement, with run.slip_bound on or off; warmed to strain 2, then eta (the
virial stress, activesusp.stress.measures) and Z (pairs with centres closer than the sum of
the radii, 2 x pairs / N) sampled every 0.1 strain to the end (the stress with the last step's
mean velocities; with the implicit tangential springs, whose dashpot k_t dt multiplies the slip,
with a fresh solve at the sampled state, ``sim.instantaneous()``, as the runner's rheology rows), with eta_rot (the rotational
viscosity) and the largest overlap of the samples; means with block-average errors. Prints
one JSON line.

    python benchmarks/work_precision/slip_bound.py TORQUE PHI on|off MAX_DISPLACEMENT SEED STRAIN [study|demo [OVERRIDE ...]]

(``demo``: the demo's physics instead, activesusp.scene.demo_scene_text(): plain frictional
contact without the study's dashpot, the benchmarks' "full" scenes; OVERRIDE: more dotted-path
overrides, e.g. interactions.frictional_contact.stiffness='fixed'.)
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from activesusp.analysis.averaging import block_average
from activesusp.scene import Scene, demo_scene_text
from activesusp.stress import measures

ROOT = Path(__file__).resolve().parents[2]


def scene(torque, phi, seed, md, slip_bound=True, which="study", overrides=()):
    """The measured scene at N = 500: the study's (stripes.toml) or the demo's physics."""
    if which not in ("study", "demo"):
        raise SystemExit(f"scene {which!r}: give study or demo (then any overrides)\n{__doc__}")
    base = (Scene.from_toml(demo_scene_text()) if which == "demo"
            else Scene.load(ROOT / "examples" / "study" / "stripes.toml"))
    return base.with_overrides(
        ["system.n=500", f"system.phi={phi}", f"system.seed={seed}", f"interactions.active_torque.torque={torque}",
         f"run.max_displacement={md}", f"run.slip_bound={'true' if slip_bound else 'false'}", *overrides])


def main(argv):
    torque, phi, bound, md, seed, strain = (float(argv[0]), float(argv[1]), argv[2], float(argv[3]), int(argv[4]),
                                            float(argv[5]))
    which = argv[6] if len(argv) > 6 else "study"
    sim = scene(torque, phi, seed, md, bound == "on", which, argv[7:]).build_simulation()
    contact = next((i for i in sim.interactions if i.name == "frictional_contact"), None)
    implicit = bool(getattr(contact, "implicit", False))
    sim.run(strain=2.0)
    s0, st0, t0 = sim.state.strain, sim.steps_run, time.process_time()
    eta, rot, z, ov = [], [], [], []
    k = 0
    while sim.state.strain < strain - 1e-9:
        k += 1
        sim.run(strain=2.0 + 0.1 * k)
        if implicit:  # the stress of the forces a solve at this state uses (as the runner's rheology rows)
            ctx, delta = sim.instantaneous()
        else:  # the last step's mean velocities (every explicit row of these notes)
            ctx, delta = sim.context(), sim.delta
        m = measures(sim, ctx, delta)
        eta.append(m["eta"])
        rot.append(m["eta_rot"])
        gap = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
        z.append(2.0 * int(np.sum(gap < 0.0)) / sim.state.n)
        ov.append(-float(gap.min()))
    e, r, zz = block_average(eta), block_average(rot), block_average(z)
    print(json.dumps(dict(scene=which, overrides=argv[7:], torque=torque, phi=phi, slip_bound=bound, md=md, seed=seed,
                          steps_per_strain=(sim.steps_run - st0) / (sim.state.strain - s0),
                          cpu_s=time.process_time() - t0, eta=e[0], eta_err=e[1], eta_rot=r[0], eta_rot_err=r[1],
                          Z=zz[0], Z_err=zz[1], max_overlap=max(ov), compiled=sim.fast_path is not None,
                          stress_velocities="instantaneous" if implicit else "last step")), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
