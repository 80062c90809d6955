"""Bad inputs, kills and signals against the CLI: each probe's exit code and the first line it
prints on stderr, as the markdown table of docs/reliability.md.

    python benchmarks/reliability/probes.py [--workdir DIR] > table.md

Scene ``B`` (n 100, phi 0.5, simple shear rate 1, stokes_drag, active_torque 20, strain 0.5)
and run directories are made in the work directory. The tests that hold each behaviour are in
tests/unit/test_reliability.py, test_messages_analysis.py and test_interrupt.py; what needs a
mount (a read-only or full file system) is described in docs/reliability.md instead.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from activesusp.testing.scenes import SCENE_B as B  # noqa: E402


def asp(*argv, timeout=120):
    p = subprocess.run([sys.executable, "-m", "activesusp.cli", *map(str, argv)], capture_output=True, text=True,
                       timeout=timeout)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()] or [ln for ln in p.stdout.splitlines() if ln.strip()]
    return p.returncode, (lines[0] if lines else ""), "Traceback" in p.stderr


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args(argv)
    w = Path(args.workdir or tempfile.mkdtemp(prefix="probes_"))
    w.mkdir(parents=True, exist_ok=True)
    b = w / "B.toml"
    b.write_text(B)
    z = w / "Z.toml"
    z.write_text(B.replace("rate = 1.0", "rate = 0.0").replace("torque = 20.0", "torque_abs = 20.0"))
    done = w / "done"
    asp("run", b, "-o", done, "--quiet", "--overwrite")
    (w / "afile").write_text("x")
    probes = [
        ("rate 0, torque_abs, strain target", ["run", z, "-o", w / "z"]),
        ("rate 0 with a relative torque", ["run", b, "-o", w / "z", "--set", "flow.rate=0"]),
        ("quiescent flow with a strain target", ["run", z, "-o", w / "z", "--set", "flow.kind=quiescent"]),
        ("strain and time both given", ["run", b, "-o", w / "z", "--set", "run.time=1"]),
        ("resume --set system.n=200", ["resume", done, "--strain", 1, "--set", "system.n=200"]),
        ("resume --set flow.kind=planar_extension", ["resume", done, "--strain", 1, "--set", "flow.kind=planar_extension"]),
        ("resume adding an interaction", ["resume", done, "--strain", 1, "--set", "interactions.lubrication.delta=0.001"]),
        ("resume with nothing to do", ["resume", done]),
        ("resume --strain -1", ["resume", done, "--strain", -1]),
        ("-o under a file", ["run", b, "-o", w / "afile" / "sub"]),
        ("scene is a directory", ["run", w, "-o", w / "z"]),
        ("n = 10 million (the demo scene)", ["run", Path(__file__).resolve().parents[2] / "examples" / "demo.toml", "-o",
                                             w / "z", "--set", "system.n=10000000"]),
        ("radii nan", ["run", b, "-o", w / "z", "--set", "system.radii=[nan]"]),
        ("seed -1", ["run", b, "-o", w / "z", "--set", "system.seed=-1"]),
        ("integrator rk4", ["run", b, "-o", w / "z", "--set", "run.integrator=rk4"]),
        ("torque nan", ["run", b, "-o", w / "z", "--set", "interactions.active_torque.torque=nan"]),
        ("both torque and torque_abs", ["run", b, "-o", w / "z", "--set", "interactions.active_torque.torque_abs=2"]),
        ("analyze --start nan", ["analyze", done, "--start", "nan"]),
        ("analyze --start -1", ["analyze", done, "--start", -1]),
        ("plot movie --fps 0", ["plot", "movie", done, "--fps", 0]),
        ("pair --torques nan", ["pair", "--torques", "nan", "-o", w / "pair"]),
        ("pair --offset -100", ["pair", "--torques", 0, "--offset", -100, "-o", w / "pair"]),
        ("pair --x0 0", ["pair", "--torques", 0, "--x0", 0, "-o", w / "pair"]),
        ("pair -o FILE", ["pair", "--torques", 0, "-o", w / "afile"]),
        ("sweep --workers 0", ["sweep", b, "-o", w / "sw", "--grid", "flow.rate=1,2", "--workers", 0]),
        ("activesusp --version", ["--version"]),
    ]
    rows = ["| probe | exit | first line printed | traceback |", "|---|---|---|---|"]
    for name, argv in probes:
        rc, line, tb = asp(*argv)
        rows.append(f"| {name} | {rc} | `{line[:160]}` | {'**yes**' if tb else 'no'} |")
    # a second writer, then kill -9 and resume
    live = w / "live"
    proc = subprocess.Popen([sys.executable, "-m", "activesusp.cli", "run", str(b), "-o", str(live), "--quiet",
                             "--set", "run.strain=1e6", "--set", "output.checkpoint_every=0.05"])
    time.sleep(8)
    for name, argv in (("second writer into a live run (--overwrite)", ["run", b, "-o", live, "--overwrite"]),
                       ("resume of a live run", ["resume", live, "--strain", 5])):
        rc, line, tb = asp(*argv)
        rows.append(f"| {name} | {rc} | `{line[:160]}` | {'**yes**' if tb else 'no'} |")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    import json

    s = json.loads((live / "summary.json").read_text())
    rows.append(f"| summary.json after kill -9 | - | `status {s['status']}, strain {s['strain']:.3g}, steps {s['steps']}` | no |")
    rc, line, tb = asp("resume", live, "--strain", s["strain"] + 0.1, "--quiet")
    s = json.loads((live / "summary.json").read_text())
    rows.append(f"| resume after kill -9 | {rc} | `segments: {', '.join(x['status'] for x in s['segments'])}` | {'**yes**' if tb else 'no'} |")
    for sig, name in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")):
        d = w / f"sig{name}"
        p = subprocess.Popen([sys.executable, "-m", "activesusp.cli", "run", str(b), "-o", str(d), "--quiet",
                              "--set", "run.strain=1e6"], stderr=subprocess.PIPE, text=True)
        time.sleep(8)
        p.send_signal(sig)
        _, err = p.communicate()
        st = json.loads((d / "summary.json").read_text())["status"]
        rows.append(f"| {name} during a run | {p.returncode} | `{err.strip().splitlines()[0][:160]}` (summary: {st}) | "
                    f"{'**yes**' if 'Traceback' in err else 'no'} |")
    print("\n".join(rows))
    if not args.workdir:
        shutil.rmtree(w, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
