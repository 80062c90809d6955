"""Copy the compact results of a study's finished points into the repository, so that a later
session never recomputes them (issue 16): per completed point, its summary.json (the run's
metadata, the steady-state rheology and the stripe measures of ``--analyze``), scene.toml and
snapshot.png, under ``docs/reproduction/data/<study>/<point>/``; the study's manifest and
collected table beside them.

    python examples/study/save_results.py runs/study [--name stripes]
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from activesusp.sweep import collect

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "docs" / "reproduction" / "data"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study")
    p.add_argument("--name", default=None, help="the study's name under docs/reproduction/data (default: its directory's)")
    args = p.parse_args(argv)
    study = Path(args.study)
    out = DATA / (args.name or study.name)
    out.mkdir(parents=True, exist_ok=True)
    manifest = json.loads((study / "sweep.json").read_text())
    saved = []
    for name, entry in manifest["points"].items():
        d = study / name
        summ = json.loads((d / "summary.json").read_text()) if (d / "summary.json").is_file() else {}
        if summ.get("status") != "completed" or "rheology" not in summ:
            continue
        t = out / name
        t.mkdir(exist_ok=True)
        for f in ("summary.json", "scene.toml", "snapshot.png"):
            if (d / f).is_file():
                shutil.copy2(d / f, t / f)
        saved.append(name)
    shutil.copy2(study / "sweep.json", out / "sweep.json")
    collect(study, out / "table.csv")
    print(f"{out}: {len(saved)} completed points saved ({', '.join(saved) or 'none yet'})")


if __name__ == "__main__":
    main()
