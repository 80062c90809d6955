"""The full model's cost per unit strain at several step bounds and skins, side by side (issue 13;
benchmarks/work_precision/looser_bound.md says where a looser bound keeps the statistics).

One process builds the scene (full_model.py's scenes: the demo's physics, seed 1) once per
configuration ``MAX_DISPLACEMENT:SKIN``, warms each to strain 1 at its own bound, then times
``--rounds`` segments of ``--segment`` strain per configuration, interleaved round by round so a
change of the machine's speed hits all alike. Prints CPU ms/step, steps/strain and CPU s/strain
(medians over the rounds) and the ratio of s/strain to the first configuration.

    python benchmarks/scaling/bound_ab.py "full N=3000" 0.01:0.2 0.02:0.2 0.02:0.3 [--rounds 5]

A configuration ``MAX_DISPLACEMENT:SKIN:implicit`` runs the frictional contact with
``tangential_springs = "implicit"`` (the slip bound then off by construction).
"""

import argparse
import statistics
import time

import full_model as FM  # the scenes and segments of full_model.py (this folder is on sys.path)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("scene", choices=sorted(FM.SCENES))
    ap.add_argument("configs", nargs="+", help="MAX_DISPLACEMENT:SKIN[:implicit]")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--segment", type=float, default=None, help="strain per segment (default: full_model.py's)")
    args = ap.parse_args(argv)
    inter, n, phi, torque, seg, target = FM.SCENES[args.scene]
    seg = args.segment or seg
    sims = {}
    for c in args.configs:
        md, skin, *springs = c.split(":")
        FM.RUN.clear()
        FM.RUN.update(max_displacement=float(md), skin=float(skin))
        ci = {**inter, "frictional_contact": {**inter["frictional_contact"],
                                              **({"tangential_springs": "implicit"} if springs == ["implicit"] else {})}}
        sim = FM.build(ci, n, phi, torque)
        sim.run(strain=FM.WARM)
        sims[c] = sim
    segs = {c: [] for c in sims}
    for _ in range(args.rounds):
        for c, sim in sims.items():
            segs[c].append(FM.segment(sim, seg))
    print(f"# {args.scene}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {args.rounds} interleaved rounds of "
          f"{seg:g} strain, target {target:g} s/strain")
    print("| max_displacement:skin | CPU ms/step | steps/strain | CPU s/strain | ratio to the first |")
    print("|---|---|---|---|---|")
    first = None
    for c, ss in segs.items():
        ms = 1e3 * statistics.median(cpu / k for cpu, _, k, _ in ss)
        sps = statistics.median(k / g for _, _, k, g in ss)
        sps_strain = ms * sps / 1e3
        first = first or sps_strain
        print(f"| {c} | {ms:.3g} | {sps:.0f} | {sps_strain:.3g} | {sps_strain / first:.2f} |", flush=True)


if __name__ == "__main__":
    main()
