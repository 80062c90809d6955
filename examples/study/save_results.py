"""Copy the compact results of a study's finished points into the repository, so that a later
session never recomputes them (issue 16). Per completed point, under
``docs/reproduction/data/<study>/<point>/``:

- ``summary.json`` (the run's metadata, the steady-state rheology and the stripe measures of
  ``--analyze``), ``scene.toml``, ``snapshot.png``;
- ``series.csv``: the stripe measures of every trajectory frame (strain, striped, count, width,
  S(k*_y), mode, the above-mean count and width, ...): the stationarity of each point;
- ``rheology.csv``: the logged rheology (strain, eta, N1, eta_rot, omega_mean, Z, max overlap)
  at the log interval, the other columns dropped;
- ``profiles.csv``: y-profiles over the steady window (the stripe measures' window), aligned on
  the stripes' dominant mode and in the lab frame: area fraction, U_x, spin relative to the free
  rotor's, in N_BINS bins;
- ``final.npz``: the last frame (positions, radii, velocities, spins, box) in float32, for
  snapshot figures coloured by any field;

- ``checkpoint.npz``: only for the points named by ``--keep-checkpoint`` (a protocol stage's
  source, examples/study/run.py): the final state, compressed, that the protocol starts from.

The trajectory stays in the run directory (a few MB per point), and so does every other point's
checkpoint: within a session the driver resumes from them; an unfinished point is parked for a
later session (examples/study/run.py --park); a point to be run longer in a later session is a
new stage with a larger ``run.strain`` (examples/study/run.py: ``long``).

The study's manifest and collected table go beside them.

    python examples/study/save_results.py runs/study [--name stripes]
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

import numpy as np

from activesusp.sweep import collect

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "docs" / "reproduction" / "data"
N_BINS = 200
RHEOLOGY_COLUMNS = ("strain", "eta", "N1", "eta_rot", "omega_mean", "frictional_contact.Z",
                    "frictional_contact.max_overlap", "frictional_contact.kn")


def _write_csv(path: Path, columns: dict) -> None:
    tmp = path.with_suffix(".tmp")
    keys = list(columns)
    n = len(next(iter(columns.values())))
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for i in range(n):
            w.writerow([f"{float(columns[k][i]):.6g}" for k in keys])
    tmp.replace(path)


def _rheology(src: Path, dst: Path) -> None:
    with open(src, newline="") as fh:
        rows = list(csv.DictReader(fh))
    cols = [c for c in RHEOLOGY_COLUMNS if rows and c in rows[0]]
    _write_csv(dst, {c: [float(r[c]) if r[c] not in ("", None) else float("nan") for r in rows] for c in cols})


def _trajectory_products(run: Path, out: Path, start: float | None) -> None:
    from activesusp.analysis.frames import read_trajectory
    from activesusp.analysis.profiles import Profiles
    from activesusp.analysis.stripes import stripe_series

    frames = read_trajectory(run / "trajectory.gsd")
    series = stripe_series(frames)
    _write_csv(out / "series.csv", series)
    if start is None:
        start = 0.5 * frames[-1].strain
    window = [f for f in frames if f.strain >= start - 1e-9]
    aligned = Profiles(nbins=N_BINS).compute(window)
    lab = Profiles(nbins=N_BINS, align=False).compute(window)
    _write_csv(out / "profiles.csv", {
        "y": aligned.y, "phi": aligned.phi, "ux": aligned.ux, "omega_rel": aligned.omega_rel,
        "phi_lab": lab.phi, "ux_lab": lab.ux, "omega_rel_lab": lab.omega_rel,
        "mode": np.full(N_BINS, float(aligned.used_mode if aligned.used_mode is not None else -1))})
    f = frames[-1]
    tmp = out / "final.tmp.npz"
    np.savez_compressed(tmp, pos=f.pos.astype(np.float32), radius=f.radius.astype(np.float32),
                        vel=f.vel.astype(np.float32), omega=f.omega.astype(np.float32),
                        box=np.array([f.box.lx, f.box.ly, f.box.h[0, 1]]), strain=f.strain, rate=f.rate, omega0=f.omega0)
    tmp.replace(out / "final.npz")


def _compressed_checkpoint(src: Path, dst: Path) -> None:
    """The checkpoint's arrays unchanged (bit for bit), in a compressed archive."""
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    tmp = dst.with_name(dst.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(dst)


def save_point(run: Path, out: Path, keep_checkpoint: bool = False) -> bool:
    """Save one completed, analyzed point; False (nothing written) otherwise."""
    summ = json.loads((run / "summary.json").read_text()) if (run / "summary.json").is_file() else {}
    if summ.get("status") != "completed" or "rheology" not in summ:
        return False
    out.mkdir(parents=True, exist_ok=True)
    for f in ("summary.json", "scene.toml", "snapshot.png"):
        if (run / f).is_file():
            shutil.copy2(run / f, out / f)
    if (run / "rheology.csv").is_file():
        _rheology(run / "rheology.csv", out / "rheology.csv")
    if (run / "trajectory.gsd").is_file():
        _trajectory_products(run, out, summ.get("microstructure", {}).get("start"))
    if keep_checkpoint and (run / "checkpoint.npz").is_file():
        _compressed_checkpoint(run / "checkpoint.npz", out / "checkpoint.npz")
    return True


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study")
    p.add_argument("--name", default=None, help="the study's name under docs/reproduction/data (default: its directory's)")
    p.add_argument("--data", default=str(DATA), help="where the saved points go (default docs/reproduction/data)")
    p.add_argument("--keep-checkpoint", action="append", default=[], metavar="POINT",
                   help="also keep this point's final checkpoint (a protocol's initial state); repeatable")
    args = p.parse_args(argv)
    study = Path(args.study)
    out = Path(args.data) / (args.name or study.name)
    out.mkdir(parents=True, exist_ok=True)
    manifest = json.loads((study / "sweep.json").read_text())
    saved = [name for name in manifest["points"]
             if save_point(study / name, out / name, keep_checkpoint=name in args.keep_checkpoint)]
    # the manifest and table describe every point saved so far, this session's and earlier ones'
    old = json.loads((out / "sweep.json").read_text()) if (out / "sweep.json").is_file() else {"points": {}}
    merged = {**manifest, "points": {**old.get("points", {}), **manifest["points"]}}
    tmp = out / "sweep.json.tmp"
    tmp.write_text(json.dumps(merged, indent=2))
    tmp.replace(out / "sweep.json")
    collect(out, out / "table.csv")
    print(f"{out}: {len(saved)} completed points saved ({', '.join(saved) or 'none yet'})")


if __name__ == "__main__":
    main()
