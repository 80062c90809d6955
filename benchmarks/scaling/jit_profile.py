"""Where the compiled step's time goes, by source line: a sampling profile of the numba kernels.

cProfile sees one call per chunk of compiled steps, and timing kernels one at a time in a
loop (fused_parts.py) misses what only the whole loop does (the near-pair selection and
gathers, the commit, the cache traffic between kernels). This script samples the running
step with Linux ``perf`` and maps every sample inside compiled code back to its source line
and enclosing function:

    python benchmarks/scaling/jit_profile.py [--scene contact|full] [--n 3000] [--strain 0.5] [--top 30]

It runs itself under ``perf record`` (Linux, ``perf`` on the PATH) with a fresh numba cache
and ``NUMBA_DEBUGINFO=1`` (every kernel compiled in the child, with line tables; the code is
the same optimized code, debug info only adds tables), warms the scene up to strain 0.05,
samples the next ``--strain`` units, then writes each kernel library's object code and
load address. Samples are kept only inside the measured window (perf's monotonic clock) and
inside compiled code; each is mapped with ``addr2line`` (innermost inlined line) and then to
the function of the source file that holds that line. Scenes: ``contact`` the contact-only
ablation (stokes_drag + frictional_contact mu = inf + active_torque), ``full`` the full model
(+ lubrication, mu = 1), both phi 0.5, T~_A +20, simple shear.

Shares are of the compiled code's samples (the Python between chunks, the list builds'
ordering, are outside; full_model.py measures the whole step).
"""

from __future__ import annotations

import argparse
import ast
import collections
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(args, work: Path) -> None:
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import activesusp._kernels as kernels
    from activesusp.scene import Scene

    inter = {"stokes_drag": {}, "frictional_contact": {"mu": float("inf")}, "active_torque": {"torque": 20.0}}
    if args.scene == "full":
        inter["frictional_contact"]["mu"] = 1.0
        inter["lubrication"] = {}
    sim = Scene.from_dict({"system": {"n": args.n, "phi": 0.5, "seed": 1},
                           "flow": {"kind": "simple_shear", "rate": 1.0},
                           "interactions": inter, "run": {"strain": 1.0}}).build_simulation()
    sim.run(strain=0.05)
    k0, c0, t0 = sim.steps_run, time.process_time(), time.monotonic()
    sim.run(strain=sim.state.strain + args.strain)
    t1, c1 = time.monotonic(), time.process_time()
    rows = []
    for m in pkgutil.iter_modules(kernels.__path__):
        mod = importlib.import_module(f"{kernels.__name__}.{m.name}")
        for name, f in vars(mod).items():
            if not (isinstance(f, CPUDispatcher) and f.__module__ == mod.__name__):
                continue
            for q, cres in enumerate(f.overloads.values()):
                lib = cres.library
                try:
                    obj = lib._get_compiled_object()
                except RuntimeError:  # loaded from a cache: no object (the cache dir is fresh, so none)
                    continue
                path = work / f"{m.name}.{name}.{q}.o"
                path.write_bytes(obj)
                sym = cres.fndesc.llvm_func_name
                rows.append({"obj": str(path), "sym": sym, "addr": lib.get_pointer_to_function(sym)})
    (work / "map.json").write_text(json.dumps({
        "window": [t0, t1], "steps": sim.steps_run - k0, "cpu_ms_per_step": 1e3 * (c1 - c0) / (sim.steps_run - k0),
        "libs": rows}))


def _section(obj: str) -> tuple[str, int]:
    """The code section of a kernel object (numba: .ltext, the large code model; else .text) and its size."""
    out = subprocess.run(["readelf", "-SW", obj], capture_output=True, text=True, check=True).stdout
    for name in (".ltext", ".text"):
        m = re.search(rf"\s{re.escape(name)}\s+PROGBITS\s+\S+\s+\S+\s+([0-9a-f]+)", out)
        if m and int(m.group(1), 16) > 0:
            return name, int(m.group(1), 16)
    raise RuntimeError(f"{obj}: no code section")


def _symbol_offset(obj: str, sym: str) -> int:
    for line in subprocess.run(["nm", obj], capture_output=True, text=True, check=True).stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == sym:
            return int(parts[0], 16)
    raise RuntimeError(f"{obj}: {sym[:40]} not found")


_FUNCS: dict[str, list] = {}


def enclosing(path: str, line: int) -> str:
    """The innermost ``def`` of ``path`` that holds ``line``."""
    if path not in _FUNCS:
        try:
            tree = ast.parse(Path(path).read_text())
            _FUNCS[path] = [(n.lineno, n.end_lineno, n.name) for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
        except (OSError, SyntaxError):
            _FUNCS[path] = []
    best = None
    for a, b, name in _FUNCS[path]:
        if a <= line <= b and (best is None or a > best[0]):
            best = (a, name)
    return best[1] if best else "?"


def analyse(work: Path, perf_data: Path, top: int) -> str:
    info = json.loads((work / "map.json").read_text())
    t0, t1 = info["window"]
    ranges = []
    for row in info["libs"]:
        sec, size = _section(row["obj"])
        base = row["addr"] - _symbol_offset(row["obj"], row["sym"])
        ranges.append((base, base + size, row["obj"], sec))
    ranges.sort()
    script = subprocess.run(["perf", "script", "-i", str(perf_data), "-F", "time,ip"], capture_output=True, text=True,
                            check=True).stdout
    per = collections.defaultdict(collections.Counter)
    n_window = 0
    for line in script.splitlines():
        parts = line.replace(":", " ").split()
        if len(parts) < 2:
            continue
        t, ip = float(parts[0]), int(parts[1], 16)
        if not t0 <= t <= t1:
            continue
        n_window += 1
        for lo, hi, obj, sec in ranges:
            if lo <= ip < hi:
                per[(obj, sec)][ip - lo] += 1
                break
    lines = collections.Counter()
    for (obj, sec), cnt in per.items():
        offs = sorted(cnt)
        res = subprocess.run(["addr2line", "-e", obj, "-j", sec] + [hex(o) for o in offs], capture_output=True,
                             text=True, check=True).stdout.splitlines()
        for o, r in zip(offs, res):
            lines[r.split(" (")[0]] += cnt[o]
    funcs = collections.Counter()
    for where, c in lines.items():
        path, _, ln = where.rpartition(":")
        funcs[(Path(path).name, enclosing(path, int(ln)) if ln.isdigit() else "?")] += c
    total = sum(lines.values())
    root = str(HERE.parent.parent / "src" / "activesusp") + "/"
    out = [f"{info['steps']} steps, {info['cpu_ms_per_step']:.3f} CPU ms/step; {n_window} samples in the window, "
           f"{total} in compiled code ({100 * total / max(n_window, 1):.0f}%)", "",
           "| share of compiled samples | file | function (source line's enclosing def) |", "|---|---|---|"]
    out += [f"| {100 * c / total:.1f}% | {f} | {fn} |" for (f, fn), c in funcs.most_common(top)]
    out += ["", "| share | source line |", "|---|---|"]
    out += [f"| {100 * c / total:.1f}% | {w.replace(root, '')} |" for w, c in lines.most_common(top)]
    return "\n".join(out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", choices=("contact", "full"), default="contact")
    p.add_argument("--n", type=int, default=3000)
    p.add_argument("--strain", type=float, default=0.5)
    p.add_argument("--top", type=int, default=30)
    p.add_argument("--freq", type=int, default=2000, help="perf sampling frequency (Hz)")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        child(args, Path(args.child))
        return 0
    if shutil.which("perf") is None:
        sys.exit("jit_profile.py needs Linux perf on the PATH")
    work = Path(tempfile.mkdtemp(prefix="jit_profile_"))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(work / "cache"), NUMBA_DEBUGINFO="1")
    data = work / "perf.data"
    cmd = ["perf", "record", "-q", "-k", "CLOCK_MONOTONIC", "-F", str(args.freq), "-o", str(data), sys.executable,
           __file__, "--child", str(work), "--scene", args.scene, "--n", str(args.n), "--strain", str(args.strain)]
    subprocess.run(cmd, env=env, check=True, stderr=subprocess.DEVNULL)
    print(f"## {args.scene}, N = {args.n}, strain {args.strain:g} sampled at {args.freq} Hz\n")
    print(analyse(work, data, args.top))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
