"""The neighbour-list skin of the full model: CPU ms/step of the compiled step for several
skins, from one warmed state (deep copies), the skins interleaved round by round.

    python benchmarks/scaling/skin.py N PHI SKINS SEGMENT [SCENE.toml [TORQUE]]
    e.g.  3000 0.5 0.3,0.2,0.1 0.03;  3000 0.7 0.2,0.1 0.01 examples/study/stripes.toml 60

(default the full model, mu = 1, T~_A 20; with SCENE, that scene file at N, PHI and TORQUE).

The dynamics do not depend on the skin (it only decides which pairs beyond the interaction
range are listed); the cost does: every listed pair enters the block factorization's pattern.
"""

import copy
import statistics
import sys
import time

from activesusp.neighbors import NeighborList
from activesusp.scene import Scene

FULL = {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}}


def main():
    n, phi = int(sys.argv[1]), float(sys.argv[2])
    skins = [float(x) for x in sys.argv[3].split(",")]
    seg = float(sys.argv[4])
    if len(sys.argv) > 5:
        over = [f"system.n={n}", f"system.phi={phi}", "run.strain=1.0"]
        if len(sys.argv) > 6:
            over.append(f"interactions.active_torque.torque={float(sys.argv[6])}")
        base = Scene.load(sys.argv[5]).with_overrides(over).build_simulation()
    else:
        base = Scene.from_dict({"system": {"n": n, "phi": phi, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
                                "interactions": copy.deepcopy(FULL), "run": {"strain": 1.0}}).build_simulation()
    base.run(strain=0.3)
    sims = {}
    for sk in skins:
        s = copy.deepcopy(base)
        s.skin = sk
        s.neighbors = NeighborList(s.cutoff, sk)  # rebuilt at the next step
        sims[sk] = s
    res = {sk: [] for sk in skins}
    for _ in range(3):
        for sk, s in sims.items():
            k0, rb, c0 = s.steps_run, s.fast_path.rebuilds, time.process_time()
            s.run(strain=s.state.strain + seg)
            k = s.steps_run - k0
            res[sk].append(((time.process_time() - c0) / k * 1e3, (s.fast_path.rebuilds - rb) / k, len(s.neighbors.pi)))
    for sk in skins:
        print(f"N={n} phi={phi} skin {sk}: CPU ms/step {statistics.median(x[0] for x in res[sk]):.3f}, "
              f"rebuilds/step {statistics.median(x[1] for x in res[sk]):.3f}, listed pairs {res[sk][-1][2]}")


if __name__ == "__main__":
    main()
