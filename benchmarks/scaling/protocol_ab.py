"""A torque switch on the compiled step against the generic step (issue 13: the protocols).

A piecewise-constant protocol (``kind = "steps"``) keeps the compiled step: each segment runs
with its values and the step landing on a breakpoint is the generic step's. This times the
demo's full model at N = 500 with the torque switched from 60 to 20 at strain 0.6, warmed to
strain 0.3, then strain 0.3 -> 0.9 (across the switch) on the compiled step and, from a deep
copy of the same state, on the generic step (CPU time; the two take the same steps).

Run:  python benchmarks/scaling/protocol_ab.py
"""

from __future__ import annotations

import copy
import time

from activesusp.scene import Scene


def main():
    sc = Scene.from_dict({
        "system": {"n": 500, "phi": 0.5, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
        "interactions": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0},
                         "active_torque": {"torque": {"of": "strain", "kind": "steps", "at": [0, 0.6],
                                                      "values": [60.0, 20.0]}}},
        "run": {"strain": 2.0}})
    a = sc.build_simulation()
    a.run(strain=0.3)
    b = copy.deepcopy(a)
    b.fast_path = None
    print("| path | CPU ms/step | steps | CPU s/strain | handed to the generic step |\n|---|---|---|---|---|")
    for sim, name in ((a, "compiled"), (b, "generic")):
        k, c = sim.steps_run, time.process_time()
        sim.run(strain=0.9)
        c = time.process_time() - c
        ho = dict(sim.fast_path.handed_over) if sim.fast_path is not None else "-"
        print(f"| {name} | {1e3 * c / (sim.steps_run - k):.3f} | {sim.steps_run - k} | {c / 0.6:.2f} | {ho} |")


if __name__ == "__main__":
    main()
