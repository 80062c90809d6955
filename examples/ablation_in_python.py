"""The paper's lubrication-only ablation composed in Python, written as a run directory that
``activesusp analyze`` reads (the same files ``activesusp run`` writes).

    python examples/ablation_in_python.py runs/lubrication_only          # N = 500, strain 20
    python examples/ablation_in_python.py runs/lub_small --n 100 --strain 0.5
    activesusp analyze runs/lubrication_only

The scene: Stokes drag + lubrication + the active torque (T~_A = +20), no contact law, at
phi = 0.5 in simple shear (MODEL.md section 4's ablation). The same composition as a scene
file is examples/lubrication_only.toml; with a Scene, ``activesusp.run_scene(scene, out)``
writes the directory in one call (scene.toml and summary.json included).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import activesusp as asp


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("output")
    p.add_argument("--n", type=int, default=500)
    p.add_argument("--strain", type=float, default=20.0)
    p.add_argument("--torque", type=float, default=20.0)
    args = p.parse_args(argv)

    state = asp.State.random(n=args.n, phi=0.5, seed=1)
    interactions = [asp.StokesDrag(), asp.Lubrication(delta=1e-3, xi_max=0.5), asp.ActiveTorque(torque=args.torque)]
    sim = asp.Simulation(state, asp.SimpleShear(rate=1.0), interactions)
    out = Path(args.output)
    sim.observers += asp.run_directory_observers(sim, out, log_every=0.05, trajectory_every=0.25,
                                                 checkpoint_every=1.0)
    sim.run(strain=args.strain)
    asp.write_run_metadata(sim, out, seed=1)  # scene.toml and summary.json, as activesusp run writes them
    print(f"{out}: {sim.state.step} steps to strain {sim.state.strain:g} ({sim.status}); "
          f"now: activesusp analyze {out}")


if __name__ == "__main__":
    main()
