"""Command-line subcommands of the analysis: ``analyze``, ``plot`` and ``pair``.

``add_subcommands(subparsers)`` registers them on the ``activesusp`` parser (cli.py);
each handler returns an exit code (0 ok, 2 bad input). Everything is read from the run
directory's files, so runs made before the analysis existed can be analysed.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_BAD_INPUT = 0, 2
# per run: snapshot, profiles, rheology, movie; over a directory of analyzed runs: width, phase
PLOT_KINDS = ("snapshot", "profiles", "rheology", "movie", "width", "phase")


def _err(msg: str) -> int:
    print(f"activesusp: error: {msg}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _warn(msg: str) -> None:
    print(f"activesusp: warning: {msg}", file=sys.stderr)


def _check_start(start) -> str | None:
    """Why ``--start`` is refused (None when it is fine)."""
    if start is None:
        return None
    if not math.isfinite(start):
        return f"--start must be a finite strain, got {start}"
    if start < 0:
        return (f"--start {start:g}: a strain cannot be negative; give a strain >= 0 "
                "(default: the second half of the run)")
    return None


def _check_directory(d: Path, what: str = "run directory") -> str | None:
    if not d.exists():
        return f"{d}: no such {what}"
    if not d.is_dir():
        return f"{d} is a file, not a {what}; give the directory a run wrote (activesusp run SCENE -o DIR)"
    return None


def _clean(obj):
    from ..observe.common import json_safe

    return json_safe(obj)


def microstructure(frames, start: float | None = None) -> dict:
    """Stripe, contact and order measures averaged over the steady window (strain >=
    ``start``, default the second half of the run), with block-average errors.

    Returns {"stripes": {...}, "Z": float, "Z_err": float, "microstructure": {...}}."""
    from .contacts import Contacts
    from .averaging import block_average
    from .order import Hexatic
    from .profiles import edge_interior_spin
    from .frames import as_frame
    from .stripes import Stripes, long_wave_peak, steady_stripes, stripe_onset, stripe_series

    if not frames:
        raise ValueError("the trajectory holds no frames")
    if start is None:
        start = 0.5 * frames[-1].strain
    window = [f for f in frames if f.strain >= start - 1e-9]
    series = stripe_series(frames)
    # the stripes have their own transient, often longer than the rheology's: their window
    # starts where log S(k*_y) is steady by the same MSER rule (at most the second half), and
    # never before the rheology's; a band signal still growing there is reported as a trend
    s_start, trend = stripe_window(series, start)
    st = steady_stripes(series, s_start)
    stripe_frames = [f for f in frames if f.strain >= s_start - 1e-9]
    onset = stripe_onset(series)
    stripes = {"striped": st["striped"], "count": st["count"], "count_err": st["count_err"],
               "width": st["width"], "width_err": st["width_err"], "gap": st["gap"],
               "gap_err": st["gap_err"], "phi_in": st["phi_in"], "phi_in_err": st["phi_in_err"],
               "count_mean": st["count_mean"], "count_mean_err": st["count_mean_err"],
               "width_mean": st["width_mean"], "width_mean_err": st["width_mean_err"], "mode": st["mode"],
               "count_matches_mode": st["count_matches_mode"], "width_mode": st["width_mode"],
               "width_mode_err": st["width_mode_err"], "phi_in_mode": st["phi_in_mode"],
               "phi_in_mode_err": st["phi_in_mode_err"], "width_conservation": st["width_conservation"],
               "width_conservation_err": st["width_conservation_err"],
               "striped_fraction": st["striped_fraction"], "s_y": st["s_y"], "s_y_err": st["s_y_err"],
               "contrast": st["contrast"], "contrast_err": st["contrast_err"],
               "onset": onset["onset"], "onset_reached": onset["onset_reached"],
               "first_striped": onset["first_striped"], "growth_rate": onset["growth_rate"],
               "growth_rate_err": onset["growth_rate_err"], "growth_window": list(onset["growth_window"]),
               "window_start": s_start, "s_y_trend": trend}
    # the cell-agnostic check (any periodic cell, Kraynik-Reinelt included, where the lab y axis is
    # not a lattice direction and the y-profile measures above do not apply): the strongest
    # long-wave density mode in any direction, over the same window
    lw = [long_wave_peak(as_frame(f))[0] for f in stripe_frames]
    lwm, lwe, _ = block_average(lw)
    shear_cell = abs(as_frame(frames[-1]).box.h[1, 0]) < 1e-12  # a Lees-Edwards cell: h[1, 0] = 0
    stripes.update(long_wave_s=lwm, long_wave_s_err=lwe, shear_cell=bool(shear_cell))
    if not shear_cell:  # the y-profile has no meaning: the verdict is the long-wave peak's
        stripes["striped"] = bool(lwm >= Stripes().s_threshold)
    z = [Contacts().compute(f).Z for f in window]
    hx, hx_in = Hexatic(), []
    psi = []
    s = Stripes()
    for f in window:
        psi.append(hx.compute(f).psi6)
        if s.compute(f).striped and s.in_band.any():
            hx_in.append(Hexatic().compute(f, s.in_band).local)
    zm, ze, _ = block_average(z)
    pm, pe, _ = block_average(psi)
    pim, pie, _ = block_average(hx_in)
    spin = edge_interior_spin(stripe_frames)
    micro = {"start": float(start), "frames": len(window), "psi6": pm, "psi6_err": pe,
             "psi6_local_in_stripes": pim, "psi6_local_in_stripes_err": pie,
             "spin_edge": spin["edge"], "spin_edge_err": spin["edge_err"],
             "spin_interior": spin["interior"], "spin_interior_err": spin["interior_err"]}
    return {"stripes": stripes, "Z": zm, "Z_err": ze, "microstructure": micro}


def stripe_window(series: dict, start: float) -> tuple[float, float]:
    """``(window_start, trend)`` of the stripe measures: the MSER start of log10 S(k*_y)
    (:func:`~activesusp.analysis.averaging.steady_start`, at most the second half of the run),
    not before ``start``; ``trend`` = (mean of S over the window's second half) / (mean over its
    first half) - 1, which a steady band signal keeps within its noise (a few 10%) and a growing one
    does not."""
    from .averaging import half_trend, steady_start

    strain = np.asarray(series["strain"], float)
    sy = np.log10(np.maximum(np.asarray(series["s_y"], float), 1e-3))
    s0 = steady_start(strain, sy) if strain.size >= 4 else start
    s0 = float(max(start, s0 if math.isfinite(s0) else start))
    return s0, half_trend(np.asarray(series["s_y"], float)[strain >= s0 - 1e-9])


def merge_summary(directory, results: dict) -> dict:
    """Merge ``results`` into DIR/summary.json (atomically) and return the merged dict;
    raises :class:`~activesusp.analysis.rheology.SummaryError` when it is unreadable."""
    from ..runner import write_atomic
    from .rheology import read_summary

    p = Path(directory) / "summary.json"
    summary = read_summary(directory)  # SummaryError (nothing written) when unreadable
    summary.update(_clean(results))
    write_atomic(p, json.dumps(summary, indent=2))
    return summary


def _table(results: dict) -> str:
    def fmt(v, e=None):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return "-"
        if isinstance(v, bool):
            return str(v)
        s = f"{v:.4g}"
        return s + (f" +- {e:.2g}" if e is not None and isinstance(e, float) and math.isfinite(e) else "")

    st, mi = results["stripes"], results["microstructure"]
    rows = [("striped", fmt(st["striped"])), ("striped fraction", fmt(st["striped_fraction"])),
            ("stripes N_s", fmt(st["count"], st["count_err"])), ("width L_s/a", fmt(st["width"], st["width_err"])),
            ("gap L_g/a", fmt(st["gap"], st["gap_err"])), ("phi_in", fmt(st["phi_in"], st["phi_in_err"])),
            ("S(k*_y)", fmt(st["s_y"], st["s_y_err"])), ("contrast", fmt(st["contrast"], st["contrast_err"])),
            ("onset strain", fmt(st["onset"]) if st["onset_reached"] else "not reached"),
            ("growth rate of S(k*_y)", fmt(st["growth_rate"], st["growth_rate_err"])),
            ("Z", fmt(results["Z"], results["Z_err"])), ("psi6", fmt(mi["psi6"], mi["psi6_err"])),
            ("psi6 local in stripes", fmt(mi["psi6_local_in_stripes"], mi["psi6_local_in_stripes_err"])),
            ("spin edge", fmt(mi["spin_edge"], mi["spin_edge_err"])),
            ("spin interior", fmt(mi["spin_interior"], mi["spin_interior_err"]))]
    head = f"steady window: strain >= {mi['start']:.4g} ({mi['frames']} frames)"
    return "\n".join([head] + [f"  {k:<24s} {v}" for k, v in rows])


def analyze_run(directory, start: float | None = None, store: bool = True, warn=None) -> tuple[dict | None, dict]:
    """What ``activesusp analyze DIR`` computes: ``(rheology, microstructure)`` (the
    :func:`~activesusp.analysis.rheology.summarize` dict or None without rheology.csv; the
    :func:`microstructure` dict or {} without trajectory.gsd), merged into summary.json when
    ``store``. Raises FileNotFoundError or ValueError, naming the file, on bad input (and
    then writes nothing). What is worked around is reported by ``warn(message)`` (default
    a UserWarning): a dropped CSV row, a cell that is not a number, an unreadable
    summary.json (the results are then returned but not stored)."""
    import warnings

    from .frames import read_trajectory
    from .rheology import SummaryError, read_summary, summarize, write_summary

    warn = warn or (lambda msg: warnings.warn(msg, stacklevel=3))
    d = Path(directory)
    status = None
    try:
        status = read_summary(d).get("status")
    except SummaryError as e:
        store = False
        warn(f"{e}; analyzing anyway, without storing the results (fix or remove it to store them)")
    if status is not None and status != "completed":
        warn(f"{d}: the run is not completed (summary.json status '{status}'): these are the results so far")
    rheo = None
    if (d / "rheology.csv").is_file():
        rheo = summarize(d, start=start, warn=warn)
    if start is None and rheo is not None:
        start = rheo["window"]["start"]
    results = {}
    traj = d / "trajectory.gsd"
    if traj.is_file():
        try:
            results = microstructure(read_trajectory(traj), start)
        except (FileNotFoundError, ValueError) as e:
            if str(traj) in str(e):
                raise
            raise type(e)(f"{traj}: {e}") from None
    elif rheo is None:
        raise ValueError(f"{d}: neither rheology.csv nor trajectory.gsd: not a run directory")
    if status is not None:
        (rheo if rheo is not None else results)["run_status"] = status
    if store:
        if rheo is not None:
            write_summary(d, rheo)
        if results:
            merge_summary(d, results)
    return rheo, results


def cmd_analyze(args) -> int:
    """Rheology (steady window by MSER on eta, N1, eta_rot unless --start) and microstructure
    (over the same window) into summary.json; a table, or JSON with --json. Bad input (an
    empty or unreadable file, a bad --start) is a one-line error, exit 2, nothing written;
    an unreadable summary.json is a warning (the results are printed, not stored)."""
    from .rheology import format_table

    bad = _check_start(args.start) or _check_directory(Path(args.directory))
    if bad:
        return _err(bad)
    try:
        rheo, results = analyze_run(args.directory, args.start, warn=_warn)
    except (FileNotFoundError, ValueError) as e:
        return _err(str(e))
    if args.json:
        print(json.dumps(_clean({**(rheo or {}), **results}), indent=2))
    else:
        if rheo is not None:
            print(format_table(rheo))
        if results:
            print(_table(results))
    return EXIT_OK


def _save(fig, path) -> None:
    from ..observe.common import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=Path(path).suffix[1:], dpi=120)


def _rheology_columns(names) -> list[str]:
    skip = {"step", "time", "strain", "dt"}
    return [c for c in names if c not in skip and not c.endswith((".kn", ".kt", "torque_z"))][:6]


def collect_runs(directory, warn=None) -> list[dict]:
    """Every analyzed run below ``directory`` (its subdirectories holding a summary.json with
    "stripes", from ``activesusp analyze``): phi, T~_A (from scene.toml) and the stripe
    measures, for figures over a sweep. A run whose summary.json or scene.toml is unreadable
    is skipped with a UserWarning (or ``warn(message)``)."""
    import tomllib
    import warnings

    from .rheology import SummaryError, read_summary

    warn = warn or (lambda msg: warnings.warn(msg, stacklevel=3))
    if Path(directory).is_file():
        return _rows_of_table(Path(directory))
    rows = []
    for s in sorted(Path(directory).glob("*/summary.json")):
        try:
            summ = read_summary(s.parent)
        except SummaryError as e:
            warn(f"{e}: run skipped")
            continue
        scene = s.parent / "scene.toml"
        if "stripes" not in summ or not scene.is_file():
            continue
        try:
            sc = tomllib.loads(scene.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            warn(f"{scene} is unreadable ({e}): run skipped")
            continue
        torque = sc.get("interactions", {}).get("active_torque", {}).get("torque")
        if not isinstance(torque, (int, float)):
            continue  # a protocol or an absolute torque: no single T~_A
        st = summ["stripes"]
        rows.append({"run": s.parent.name, "phi": float(summ.get("phi", math.nan)), "torque": float(torque),
                     "striped": bool(st.get("striped")), "width": st.get("width"), "width_err": st.get("width_err"),
                     "phi_in": st.get("phi_in")})
    return rows


def _rows_of_table(path: Path) -> list[dict]:
    """The rows of a study's table (``activesusp collect``) that :func:`collect_runs` gives:
    analyzed points with a single T~_A."""
    import csv

    def num(v):
        try:
            return float(v)
        except (TypeError, ValueError):
            return None

    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = {"point", "phi", "torque", "stripes_striped", "stripes_width"}
        if not need <= set(reader.fieldnames or ()):
            raise ValueError(f"{path}: not a study table (activesusp collect); it lacks the columns "
                             f"{sorted(need - set(reader.fieldnames or ()))}")
        rows = []
        for r in reader:
            if num(r["torque"]) is None or r["stripes_striped"] == "":
                continue
            rows.append({"run": r["point"], "phi": num(r["phi"]), "torque": num(r["torque"]),
                         "striped": r["stripes_striped"].strip().lower() in ("true", "1"),
                         "width": num(r["stripes_width"]), "width_err": num(r.get("stripes_width_err")),
                         "phi_in": num(r.get("stripes_phi_in"))})
    return rows


def _sweep_figure(kind, d):
    rows = collect_runs(d, warn=_warn)
    if not rows:
        raise ValueError(f"{d}: no analyzed runs below it (run `activesusp analyze` on each run first)")
    from ..plot.figures import linear_fit, phase_diagram, width_vs_torque

    st = [r for r in rows if r["striped"] and r["width"] is not None]
    if kind == "width":
        if not st:
            raise ValueError(f"{d}: no striped run to plot a width for")
        err = [r["width_err"] if r["width_err"] is not None else math.nan for r in st]
        err = None if any(not math.isfinite(e) or e <= 0 for e in err) else err
        return width_vs_torque([r["torque"] for r in st], [r["width"] for r in st], err).figure
    if len(st) < 2:
        raise ValueError(f"{d}: the phase boundary needs the width law, i.e. at least two striped runs")
    p, _ = linear_fit([r["torque"] for r in st], [r["width"] for r in st])
    phi_in = float(np.mean([r["phi_in"] for r in st if r["phi_in"] is not None]))
    return phase_diagram([r["phi"] for r in rows], [r["torque"] for r in rows], [r["striped"] for r in rows],
                         p, phi_in).figure


def cmd_plot(args) -> int:
    bad = _check_start(args.start)
    if bad:
        return _err(bad)
    if args.kind == "movie" and args.fps < 1:
        return _err(f"--fps {args.fps}: frames per second must be a positive integer, e.g. --fps 8")
    d = Path(args.directory)
    table = args.kind in ("width", "phase") and d.is_file() and d.suffix == ".csv"  # a study's table
    bad = None if table else _check_directory(d, "run directory" if args.kind not in ("width", "phase") else "directory")
    if bad:
        return _err(bad)
    try:
        out = _plot(args, d)
    except (FileNotFoundError, ValueError) as e:
        return _err(str(e))
    print(out)
    return EXIT_OK


def _plot(args, d: Path) -> Path:
    """Write the figure ``args.kind`` of ``d``; returns its path. ValueError on bad input."""
    from matplotlib.figure import Figure

    from .frames import open_trajectory

    if args.kind in ("width", "phase"):  # over a directory of runs (a sweep), or its collected table
        fig = _sweep_figure(args.kind, d)
        out = (d.parent if d.is_file() else d) / f"{args.kind}.png"
        _save(fig, out)
        return out
    traj_path = d / "trajectory.gsd"
    if args.kind != "rheology" and not traj_path.is_file():
        raise ValueError(f"{d}: no trajectory.gsd; run with output.trajectory_every > 0")
    if args.kind == "snapshot":
        from ..plot.snapshot import snapshot

        with open_trajectory(traj_path) as t:
            if len(t) == 0:
                raise ValueError(f"{traj_path}: the trajectory holds no frames")
            ax = snapshot(t[len(t) - 1])
        out = d / "snapshot.png"
        _save(ax.figure, out)
    elif args.kind == "profiles":
        from ..plot.figures import profiles_figure
        from .frames import read_trajectory, steady_frames
        from .profiles import Profiles

        every = read_trajectory(traj_path)
        if not every:
            raise ValueError(f"{traj_path}: the trajectory holds no frames")
        frames = steady_frames(every, args.start)
        if not frames:
            raise ValueError(f"{traj_path}: no frame at strain >= --start {args.start:g} (the last is at strain "
                             f"{every[-1].strain:g}); give a smaller --start")
        out = d / "profiles.png"
        _save(profiles_figure(Profiles().compute(frames)), out)
    elif args.kind == "rheology":
        from ..plot.figures import rheology_axes
        from .rheology import read_table

        p = d / "rheology.csv"
        if not p.is_file():
            raise ValueError(f"{d}: no rheology.csv")
        table = read_table(d, warn=_warn)
        cols = _rheology_columns(table.dtype.names)
        if not cols:
            raise ValueError(f"{p}: no columns to plot")
        start = args.start if args.start is not None else 0.5 * float(np.nanmax(table["strain"]))
        fig = Figure(figsize=(6.0, 1.8 * len(cols) + 0.6), layout="constrained")
        for ax, c in zip(fig.subplots(len(cols), 1, sharex=True, squeeze=False)[:, 0], cols):
            rheology_axes(table, [c], ax=ax, steady_start=start)
        out = d / "rheology.png"
        _save(fig, out)
    else:
        from ..plot.movie import write_movie

        out = d / "movie.gif"
        with open_trajectory(traj_path) as t:
            write_movie(out, t, fps=args.fps)
    return out


def cmd_pair(args) -> int:
    from ..plot.figures import pair_axes
    from .pair import check_pair, pair_trajectories, save_pair_trajectories

    d = Path(args.output)
    try:
        for t in args.torques:
            check_pair(t, offset=args.offset, x0=args.x0, flag="--")
    except ValueError as e:
        return _err(str(e))
    if d.exists() and not d.is_dir():
        return _err(f"-o {d} is an existing file, not a directory; give a directory for pair.csv and pair.png")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return _err(f"-o {d}: cannot create the directory ({e.strerror or e}); choose another -o")
    trajs = pair_trajectories(args.torques, offset=args.offset, x0=args.x0)
    save_pair_trajectories(d / "pair.csv", trajs)
    _save(pair_axes(trajs).figure, d / "pair.png")
    print(f"  {'T~_A':>8s} {'dy initial':>11s} {'dy final':>9s} {'min r/a':>8s}")
    for t, p in trajs.items():
        print(f"  {t:8.4g} {p.initial_offset:11.4g} {p.final_offset:9.4g} {p.min_distance:8.4g}")
    print(f"-> {d / 'pair.csv'}, {d / 'pair.png'}")
    return EXIT_OK


def add_subcommands(subparsers) -> None:
    """Register ``analyze``, ``plot`` and ``pair`` on an argparse subparsers object."""
    a = subparsers.add_parser("analyze", help="stripe/contact/order measures of a run directory")
    a.add_argument("directory")
    a.add_argument("--json", action="store_true", help="print the results as JSON")
    a.add_argument("--start", type=float, default=None,
                   help="first strain of the steady window (default: the second half of the run)")
    a.set_defaults(func=cmd_analyze)

    p = subparsers.add_parser("plot", help="figures of a run directory (PNG/GIF written into it)")
    p.add_argument("kind", choices=PLOT_KINDS)
    p.add_argument("directory", help="a run directory; for width and phase a study directory or its table.csv")
    p.add_argument("--start", type=float, default=None, help="steady window start (strain)")
    p.add_argument("--fps", type=int, default=8, help="movie frames per second (a positive integer)")
    p.set_defaults(func=cmd_plot)

    q = subparsers.add_parser("pair", help="the pair experiment: two rotors passing in shear")
    q.add_argument("--torques", type=float, nargs="+", required=True, metavar="T", help="values of T~_A")
    q.add_argument("-o", "--output", required=True, help="directory for pair.csv and pair.png")
    q.add_argument("--offset", type=float, default=1.0, help="initial y offset (units of a)")
    q.add_argument("--x0", type=float, default=6.0, help="initial upstream distance (units of a)")
    q.set_defaults(func=cmd_pair)
