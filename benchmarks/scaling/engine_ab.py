"""Engine A/B for issue 15 (and 13): CPU ms/step of fixed scenes, run from the source tree (a git worktree)
given as argv[1]; the contact stiffness targets pinned at 2% so every tree runs the same
physics. Prints one JSON line per case."""
import sys, json, time
sys.path.insert(0, sys.argv[1] + "/src")
import numpy as np
from activesusp.scene import Scene
from activesusp.solve import DirectSolver
import activesusp
def build(inter, n, seed=1):
    return Scene.from_dict({"system": {"n": n, "phi": 0.5, "seed": seed}, "flow": {"kind": "simple_shear", "rate": 1.0},
                            "interactions": inter, "run": {"strain": 1.0}}).build_simulation()
fc = {"mu": float("inf"), "target_overlap": 0.02, "target_stretch": 0.02}
CONTACT = {"stokes_drag": {}, "frictional_contact": fc, "active_torque": {"torque": 20.0}}
FULL = {"stokes_drag": {}, "lubrication": {}, "frictional_contact": fc, "active_torque": {"torque": 20.0}}
cases = sys.argv[2].split(",")
for case in cases:
    kind, n = case.split(":"); n = int(n)
    sim = build(FULL if kind.startswith("full") else CONTACT, n)
    if kind in ("contact_generic", "full_generic_qdldl"):
        sim.fast_path = None
    if kind == "full_generic_qdldl":
        sim.solver = DirectSolver("qdldl", spd_check_every=16)
    sim.run(strain=0.2)
    seg = 0.05 if n <= 500 else 0.02
    out = []
    for r in range(3):
        k0, g0, c0 = sim.steps_run, sim.state.strain, time.process_time()
        sim.run(strain=sim.state.strain + seg)
        out.append(((time.process_time() - c0) / (sim.steps_run - k0) * 1e3, (sim.steps_run - k0) / (sim.state.strain - g0)))
    print(json.dumps({"tree": sys.argv[1], "case": case, "cpu_ms_step": sorted(x[0] for x in out)[1],
                      "steps_strain": sorted(x[1] for x in out)[1], "fast_path": sim.fast_path is not None}), flush=True)
