"""The neighbour-list skin of the full model: CPU ms/step of the compiled step for several
skins, from one warmed state (deep copies), the skins interleaved round by round.

    python benchmarks/scaling/skin.py N PHI SKINS SEGMENT      e.g.  3000 0.5 0.3,0.2,0.1 0.03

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
