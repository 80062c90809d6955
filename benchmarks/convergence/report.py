"""Tables and figures of the convergence study from the run directories of ``run.py``.

    python benchmarks/convergence/report.py RUNS [--out benchmarks/convergence]

For every completed run it writes the compact result ``OUT/results/NAME.json`` (the stripe
series S(k*_y), S_x, contrast, verdict and band count per frame; onset, growth rate, the bands
at the end, eta, Z, cost), so the tables can be rebuilt without the trajectories
(``--from-json``); then ``OUT/results.md`` (the tables) and ``OUT/growth.png`` (S(k*_y) against
strain for every stripes run, one panel per knob).

Windows: stripes runs (N = 2000, strain 60): bands, S(k*_y) and contrast over strain 50-60 (the
end of the run), eta and Z over 40-60; rheology runs (N = 500, strain 30): eta, N1, eta_rot and
Z over the steady window that MSER picks (activesusp analyze's default). Errors: block averages
within a run; over seeds, the standard error of the mean (``over_seeds``).

Verdict per knob: a result is converged at the default when the default's value and the value at
the tightest setting of that knob (auto 0.5%, k_n = 1e5 for the stiffness; max_displacement
2e-3; delta 1e-4) differ by less than their combined error (the errors added in quadrature; a
stripes quantity measured on one seed only gets the default's seed-to-seed standard deviation).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from run import SEEDS, TORQUES, VARIANTS  # noqa: E402

STRIPE_END = 50.0
STRIPE_RHEO = 40.0
#: per knob: the variants in order from the default to the tightest setting
AXES = {
    "contact model": ["default", "study_tn1e-3", "study_tn1e-2", "study_tn0"],
    "stiffness": ["default", "auto1pct", "auto0.5pct", "auto0.2pct", "auto0.1pct", "kn1e4", "kn1e5"],
    "step bound": ["default", "md5e-3", "md2e-3"],
    "delta": ["default", "delta1e-4"],
    "initial state": ["default", "rsa", "compress"],
}
TIGHTEST = {"stiffness": ["auto0.5pct", "kn1e5"], "step bound": ["md2e-3"], "delta": ["delta1e-4"]}
LABEL = {"default": "baseline (continuous model, auto 2%, 1e-2, delta 1e-3, relax)",
         "study_tn1e-3": "study's model t_n = 1e-3", "study_tn1e-2": "study's model t_n = 1e-2",
         "study_tn0": "study's model t_n = 0", "auto1pct": "auto 1%", "auto0.5pct": "auto 0.5%", "auto0.2pct": "auto 0.2%", "auto0.1pct": "auto 0.1%",
         "kn1e4": "k_n = 1e4 fixed", "kn1e5": "k_n = 1e5 fixed", "md5e-3": "max_displacement 5e-3",
         "md2e-3": "max_displacement 2e-3", "delta1e-4": "delta 1e-4", "rsa": "RSA packing",
         "compress": "compressed from phi/5"}


def _f(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)


def analyze_run(d: Path) -> dict | None:
    """The compact result of one completed run directory (None if it is not completed)."""
    from activesusp.analysis.commands import microstructure
    from activesusp.analysis.frames import read_trajectory
    from activesusp.analysis.rheology import summarize
    from activesusp.analysis.stripes import steady_stripes, stripe_onset, stripe_series

    try:
        summ = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if summ.get("status") != "completed":
        return None
    stripes_run = d.name.startswith("stripe_")
    frames = read_trajectory(d)
    series = stripe_series(frames)
    onset = stripe_onset(series)
    end = steady_stripes(series, STRIPE_END if stripes_run else None)
    rheo = summarize(d, start=STRIPE_RHEO if stripes_run else None)
    micro = microstructure(frames, rheo["window"]["start"])
    r = rheo["rheology"]

    def me(key):
        return (_f(r[key]["mean"]), _f(r[key]["err"])) if key in r else (None, None)

    out = {
        "name": d.name, "steps_per_strain": summ.get("steps_per_strain"),
        "seconds_per_strain": summ.get("seconds_per_strain"), "machine": summ.get("machine"),
        "finished": summ.get("finished"),
        "window_rheology": rheo["window"]["start"],
        "eta": me("eta"), "N1": me("N1"), "eta_rot": me("eta_rot"), "Z": (_f(micro["Z"]), _f(micro["Z_err"])),
        "max_overlap": _f(r.get("frictional_contact.max_overlap", {}).get("max")),
        "onset": _f(onset["onset"]), "onset_reached": onset["onset_reached"],
        "first_striped": _f(onset["first_striped"]),
        "growth_rate": (_f(onset["growth_rate"]), _f(onset["growth_rate_err"])),
        "growth_window": [_f(x) for x in onset["growth_window"]],
        "end": {k: (_f(end[k]), _f(end[f"{k}_err"])) for k in ("count", "width", "gap", "phi_in", "s_y", "contrast")},
        "end_striped_fraction": _f(end["striped_fraction"]),
        "series": {k: [_f(x) for x in series[k]] for k in ("strain", "s_y", "s_x", "contrast", "striped", "count")},
    }
    return out


def _pm(v, e=None, fmt="{:.3g}"):
    if v is None or not math.isfinite(v):
        return "-"
    s = fmt.format(v)
    return s + (f" ± {e:.2g}" if e is not None and math.isfinite(e) else "")


def _seed_stat(results, variant, get):
    from activesusp.analysis.stripes import over_seeds

    vals = [get(results[f"stripe_{variant}_s{s}"]) for s in SEEDS if f"stripe_{variant}_s{s}" in results]
    return over_seeds([v for v in vals if v is not None]) + (vals,)


def stripes_table(results) -> list[str]:
    rows = ["| variant | onset strain (s1, s2) | growth rate sigma | N_s at 50-60 | width L_s/a | phi_in | S(k*_y) at 50-60 | eta (40-60) | Z (40-60) | steps/strain | s/strain |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in VARIANTS:
        if not any(f"stripe_{v}_s{s}" in results for s in SEEDS):
            continue
        cells = [LABEL[v]]
        m, e, n, vals = _seed_stat(results, v, lambda r: r["onset"])
        runs = [results.get(f"stripe_{v}_s{s}") for s in SEEDS]
        each = ", ".join("-" if r is None else (f"{r['onset']:.3g}" if r["onset_reached"] else f">{r['series']['strain'][-1]:.0f}")
                         for r in runs)
        cells.append(f"{_pm(m, e)} ({each})")
        for get in (lambda r: r["growth_rate"][0], lambda r: r["end"]["count"][0], lambda r: r["end"]["width"][0],
                    lambda r: r["end"]["phi_in"][0], lambda r: r["end"]["s_y"][0], lambda r: r["eta"][0],
                    lambda r: r["Z"][0], lambda r: r["steps_per_strain"], lambda r: r["seconds_per_strain"]):
            m, e, n, _ = _seed_stat(results, v, get)
            cells.append(_pm(m, e if n > 1 else None))
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def rheology_table(results) -> list[str]:
    head = "| variant | " + " | ".join(f"eta {t}" for t in TORQUES) + " | " + " | ".join(f"Z {t}" for t in TORQUES) + " | steps/strain (T+20) |"
    rows = [head, "|" + "---|" * (2 + 2 * len(TORQUES))]
    for v in VARIANTS:
        rs = [results.get(f"rheo_{v}_{t}") for t in TORQUES]
        if not any(rs):
            continue
        cells = [LABEL[v]]
        cells += [_pm(*r["eta"]) if r else "-" for r in rs]
        cells += [_pm(*r["Z"]) if r else "-" for r in rs]
        cells.append(_pm(rs[0]["steps_per_strain"]) if rs[0] else "-")
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def _quantities(results):
    """(label, getter returning (value, error) for a variant) of every reported quantity."""
    q = []
    for key, lab in (("onset", "onset"), ("growth", "growth rate"), ("count", "N_s"), ("width", "width"),
                     ("phi_in", "phi_in"), ("eta", "eta (stripes)"), ("Z", "Z (stripes)")):
        def get(v, key=key):
            def pick(r):
                if key == "onset":
                    return r["onset"]
                if key == "growth":
                    return r["growth_rate"][0]
                if key in ("eta", "Z"):
                    return r[key][0]
                return r["end"][key][0]
            m, e, n, _ = _seed_stat(results, v, pick)
            return m, e
        q.append((lab, get))
    for t in TORQUES:
        for key in ("eta", "Z"):
            def get(v, key=key, t=t):
                r = results.get(f"rheo_{v}_{t}")
                return tuple(r[key]) if r else (None, None)
            q.append((f"{key} rheology {t}", get))
    return q


#: the stripes-scene quantities, whose error is the spread over seeds
SEED_QUANTITIES = ("onset", "growth rate", "N_s", "width", "phi_in", "eta (stripes)", "Z (stripes)")


def verdicts(results) -> list[str]:
    rows = ["| knob | quantity | default | tightest | difference / combined error | converged |",
            "|---|---|---|---|---|---|"]
    for axis, tight in TIGHTEST.items():
        for t in tight:
            for lab, get in _quantities(results):
                d, de = get("default")
                x, xe = get(t)
                if d is None or x is None or not (math.isfinite(d) and math.isfinite(x)):
                    continue  # not run (yet), or never reached (an onset beyond the run)
                single = lab in SEED_QUANTITIES and (xe is None or not math.isfinite(xe))
                if single and de is not None and math.isfinite(de):
                    xe = de * math.sqrt(len(SEEDS))  # one seed: the default's seed-to-seed spread
                err = math.hypot(de or 0.0, xe or 0.0)
                z = abs(d - x) / err if err > 0 else math.inf
                rows.append(f"| {axis} ({LABEL[t]}) | {lab} | {_pm(d, de)} | {_pm(x, xe)} | {z:.2g} | "
                            f"{'yes' if z <= 1.0 else ('within 2 sigma' if z <= 2.0 else '**no**')} |")
    return rows


def figure(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 3, figsize=(13.5, 7.6), sharey=True)
    axes = grid.ravel()
    axes[-1].axis("off")
    for ax, (axis, vs) in zip(axes, AXES.items()):
        for k, v in enumerate(vs):
            for s, ls in zip(SEEDS, ("-", "--")):
                r = results.get(f"stripe_{v}_s{s}")
                if r is None:
                    continue
                ax.semilogy(r["series"]["strain"], r["series"]["s_y"], ls, color=f"C{k}", lw=1.1,
                            label=LABEL[v].split(" (")[0] if s == SEEDS[0] else None)
        ax.axhline(10.0, color="0.5", lw=0.8, ls=":")
        ax.set_title(axis)
        ax.set_xlabel("strain")
        ax.legend(fontsize=7)
    for ax in grid[:, 0]:
        ax.set_ylabel("S(k*_y)  (solid seed 1, dashed seed 2)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="?", help="directory of the run directories")
    ap.add_argument("--out", default=str(HERE))
    ap.add_argument("--from-json", action="store_true", help="rebuild the tables from OUT/results/*.json only")
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "results").mkdir(parents=True, exist_ok=True)
    if not args.from_json:
        if not args.runs:
            ap.error("give RUNS or --from-json")
        from activesusp.runner import write_atomic

        for d in sorted(Path(args.runs).iterdir()):
            target = out / "results" / f"{d.name}.json"
            if target.is_file() or not d.is_dir():
                continue
            r = analyze_run(d)
            if r is not None:
                write_atomic(target, json.dumps(r, indent=1))
                print(f"analyzed {d.name}", flush=True)
    results = {p.stem: json.loads(p.read_text()) for p in sorted((out / "results").glob("*.json"))}
    lines = ["# Convergence study: results (generated by benchmarks/convergence/report.py)", "",
             f"{len(results)} completed runs. Stripes: N = 2000, phi = 0.5, T~_A = +20, strain 60, seeds "
             f"{', '.join(map(str, SEEDS))} (mean ± standard error over seeds). Rheology: N = 500, strain 30, seed 1 "
             "(block-average errors, MSER window).", "", "## Stripes scene", ""]
    lines += stripes_table(results) + ["", "## Rheology scene", ""] + rheology_table(results)
    lines += ["", "## Converged at the defaults?", ""] + verdicts(results) + [""]
    (out / "results.md").write_text("\n".join(lines))
    if any(k.startswith("stripe_") for k in results):
        figure(results, out / "growth.png")
    print(f"wrote {out / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
