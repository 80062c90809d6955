"""Z counted with a gap tolerance (Contacts(source="positions", tol)) over strain 15-30 of the
rheology runs of the stiffness series: python benchmarks/convergence/z_tolerance.py (needs the run
directories in /root/conv/runs, or edit the path). Output: z_tolerance.txt; docs/convergence.md."""
import numpy as np, sys
from activesusp.analysis.frames import read_trajectory
from activesusp.analysis.contacts import Contacts
from activesusp.analysis.averaging import block_average
for t in ("T0", "Tp20", "Tm20"):
    for v in ("default", "auto1pct", "auto0.5pct", "auto0.2pct", "auto0.1pct", "kn1e4", "kn1e5"):
        fr = read_trajectory(f"/root/conv/runs/rheo_{v}_{t}", start=15.0)
        out = []
        for tol in (0.0, 1e-3, 1e-2):
            z = [Contacts(source="positions", tol=tol).compute(f).Z for f in fr]
            m, e, _ = block_average(z)
            out.append(f"{m:.3f}±{e:.3f}")
        print(t, f"{v:11s}", "Z(h<0)", out[0], " Z(h<1e-3)", out[1], " Z(h<1e-2)", out[2], flush=True)
