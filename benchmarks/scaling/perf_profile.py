"""Where a compiled step's time goes, by compiled function: Linux ``perf`` on a warmed run.

cProfile and py-spy see one call per chunk of compiled steps. ``perf`` samples the machine
code, but numba's functions live in anonymous memory that perf cannot name; this script
writes the ``/tmp/perf-PID.map`` that perf reads for such code (one line per compiled
function of ``pc_steps``' library: address, size, name), then samples its own process with
``perf record -e cpu-clock`` while it runs the scene, and prints the share of samples per
function. Numba inlines small kernels (``contact_springs`` into ``_solve``, the pair loops
of ``advance_stretch`` and ``contact_stats`` into ``pc_steps``): a row is a compiled
function with what LLVM inlined into it.

The map needs the functions compiled in this process (a cache-loaded library has no module
to name its code), so the script points NUMBA_CACHE_DIR at a fresh directory: every run
compiles first (a minute or two).

Run:  python benchmarks/scaling/perf_profile.py [--n 3000] [--scene contact|full] [--strain 1.0]
      [--max-displacement 2e-2]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="activesusp_perf_numba_")

SCENES = {
    "contact": {"stokes_drag": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}},
    "full": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}},
}


def write_map(dispatcher, path):
    """The perf map of every function of the dispatcher's compiled libraries."""
    rows = []
    for cres in dispatcher.overloads.values():
        lib = cres.library
        for f in lib._final_module.functions:
            if f.is_declaration:
                continue
            a = lib.get_pointer_to_function(f.name)
            if a:
                rows.append((a, f.name))
    rows.sort()
    with open(path, "w") as fh:
        for k, (a, name) in enumerate(rows):
            size = rows[k + 1][0] - a if k + 1 < len(rows) else 0x10000
            fh.write(f"{a:x} {size:x} {name}\n")
    return len(rows)


def short(symbol):
    """``activesusp._kernels.contact.heun_stretch`` from a numba-mangled name (Itanium-style
    nested name: ``_ZN`` then length-prefixed parts); other symbols as they are."""
    if not symbol.startswith("_ZN"):
        return symbol
    parts, k = [], 3
    while k < len(symbol) and symbol[k].isdigit():
        e = k
        while e < len(symbol) and symbol[e].isdigit():
            e += 1
        ln = int(symbol[k:e])
        parts.append(symbol[e:e + ln])
        k = e + ln
    return ".".join(parts) or symbol


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--phi", type=float, default=0.5)
    ap.add_argument("--scene", choices=sorted(SCENES), default="contact")
    ap.add_argument("--strain", type=float, default=1.0, help="the sampled strain (after a warm-up of 0.05)")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--max-displacement", type=float, default=None,
                    help="run.max_displacement (default: the scene default, 1e-2)")
    args = ap.parse_args(argv)
    if shutil.which("perf") is None:
        sys.exit("perf_profile.py needs Linux perf on PATH (e.g. the linux-tools package of your kernel)")
    from activesusp import fastpath as FP
    from activesusp.scene import Scene

    sc = Scene.from_dict({"system": {"n": args.n, "phi": args.phi, "seed": 1},
                          "flow": {"kind": "simple_shear", "rate": 1.0}, "interactions": SCENES[args.scene],
                          "run": {"strain": 1e9, **({"max_displacement": args.max_displacement}
                                                     if args.max_displacement else {})}})
    sim = sc.build_simulation()
    sim.run(strain=0.05)
    mapped = write_map(FP.K.pc_steps, f"/tmp/perf-{os.getpid()}.map")
    data = os.path.join(tempfile.mkdtemp(), "perf.data")
    perf = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", "999", "-p", str(os.getpid()), "-o", data],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    c0, k0 = time.process_time(), sim.steps_run
    sim.run(strain=sim.state.strain + args.strain)
    cpu = time.process_time() - c0
    steps = sim.steps_run - k0
    time.sleep(0.5)
    perf.terminate()
    perf.wait()
    rep = subprocess.run(["perf", "report", "-i", data, "--sort", "symbol", "--stdio", "-q"], capture_output=True,
                         text=True).stdout
    rows = []
    for line in rep.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+\[\.\]\s+(\S+)", line)
        if m:
            rows.append((float(m.group(1)), short(m.group(2))))
    md = f", max_displacement {args.max_displacement:g}" if args.max_displacement else ""
    print(f"N = {args.n}, phi {args.phi}, scene {args.scene}{md}: {steps} steps, {1e6 * cpu / steps:.0f} CPU us/step "
          f"({mapped} compiled functions mapped); share of the samples (perf cpu-clock, whole process):")
    print("| share | function |")
    print("|---|---|")
    for share, name in rows[:args.top]:
        print(f"| {share:.1f}% | {name} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
