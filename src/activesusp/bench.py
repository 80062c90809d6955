"""``activesusp bench``: a short benchmark of this machine on the three kinds of scene.

For each kind the demo scene (phi = 0.5, T~_A = +20, simple shear, the default adaptive step)
is run with a subset of its interactions and timed in seconds of wall time and steps per unit
strain::

    drag+torque    stokes_drag + active_torque                  diagonal solve, no pairs
    contact        + frictional_contact (no dashpots)           diagonal solve, pair forces
                                                                (the fused compiled step)
    full           + lubrication (the demo)                     sparse SPD solve (block
                                                                LDL^T), the compiled step

at N = 500 (``--full``: also N = 3000). Each case starts from a random configuration, takes a
short warm-up (strain 0.01: JIT loading, first pair list; not timed), then runs in chunks of
100 steps until its strain target or its time budget is reached. The early strain of a random start
has fewer contacts than the steady state, so the full model costs somewhat more per strain
in a long run; compare machines with the same command.

Example
-------
>>> from activesusp.bench import run_bench, format_table
>>> rows = run_bench(n=40, strain=0.005)  # doctest: +SKIP
>>> print(format_table(rows))  # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
import platform
import time

CASES = (
    ("drag+torque", ("stokes_drag", "active_torque")),
    ("contact", ("stokes_drag", "frictional_contact", "active_torque")),
    ("full", ("stokes_drag", "lubrication", "frictional_contact", "active_torque")),
)

#: per-case (strain target, wall-time budget in s) in the quick and full modes
_LIMITS = {
    "drag+torque": (2.0, 4.0),
    "contact": (0.5, 8.0),
    "full": (0.5, 10.0),
}
_WARMUP = 0.01


def scene_for(kind: str, n: int):
    """The demo scene with the interactions of ``kind`` (a name of :data:`CASES`), N = n."""
    from .scene import demo_scene_text
    from .scene import Scene

    names = dict(CASES)[kind]
    data = Scene.from_toml(demo_scene_text()).to_dict()
    data["system"]["n"] = int(n)
    data["interactions"] = {k: v for k, v in data["interactions"].items() if k in names}
    data["output"].update(log_every=0.0, trajectory_every=0.0, checkpoint_every=0.0, snapshot=False, stress=False)
    return Scene.from_dict(data)


def time_case(kind: str, n: int, strain: float | None = None, seconds: float | None = None) -> dict:
    """Time one case: returns a row (see :func:`run_bench`)."""
    target, budget = _LIMITS[kind]
    target = target if strain is None else float(strain)
    budget = budget if seconds is None else float(seconds)
    scene = scene_for(kind, n)
    sim = scene.build_simulation()
    sim.run(strain=_WARMUP)
    w0, s0, g0 = sim.wall_time, sim.steps_run, sim.state.strain
    while sim.state.strain - g0 < target and sim.wall_time - w0 < budget:
        sim.run(steps=100)  # by steps: no step is shortened to land on a strain
    dg = sim.state.strain - g0
    dw = sim.wall_time - w0
    steps = sim.steps_run - s0
    return {
        "case": kind,
        "n": int(n),
        "solver": type(sim.solver).__name__,
        "step": "fused" if sim.fast_path is not None else "generic",
        "strain": float(dg),
        "steps": int(steps),
        "steps_per_strain": steps / dg if dg > 0 else math.nan,
        "s_per_strain": dw / dg if dg > 0 else math.nan,
        "ms_per_step": 1e3 * dw / steps if steps else math.nan,
    }


def run_bench(quick: bool = True, n: int | None = None, strain: float | None = None,
              seconds: float | None = None, progress=None) -> list[dict]:
    """Time the three scene kinds; one row per (kind, N).

    quick : N = 500 only (about a minute); otherwise N = 500 and N = 3000.
    n, strain, seconds : override the sizes, the strain per case and the time budget per case
        (for tests and quick checks).

    Each row: ``case``, ``n``, ``solver`` (the class that solved), ``step`` ("fused": the
    compiled step of :mod:`activesusp.fastpath`, or "generic"), ``strain`` (timed),
    ``steps``, ``steps_per_strain``, ``s_per_strain`` (wall seconds per unit strain),
    ``ms_per_step``.
    """
    sizes = (int(n),) if n is not None else ((500,) if quick else (500, 3000))
    rows = []
    for size in sizes:
        for kind, _ in CASES:
            if progress is not None:
                progress(f"{kind} N={size} ...")
            rows.append(time_case(kind, size, strain=strain, seconds=seconds))
    return rows


def format_table(rows: list[dict]) -> str:
    """A plain-text table of :func:`run_bench` rows."""
    head = ("case", "N", "solver", "step", "strain", "steps", "steps/strain", "s/strain", "ms/step")
    body = [(r["case"], str(r["n"]), r["solver"], r["step"], f"{r['strain']:.3g}", str(r["steps"]),
             f"{r['steps_per_strain']:.4g}", f"{r['s_per_strain']:.4g}", f"{r['ms_per_step']:.3g}") for r in rows]
    widths = [max(len(h), *(len(b[k]) for b in body)) if body else len(h) for k, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths))
    out = [line, "-" * len(line)]
    out += ["  ".join(c.ljust(w) for c, w in zip(b, widths)) for b in body]
    return "\n".join(out)


def machine_line() -> str:
    try:
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        load = "n/a"
    return f"{platform.node()} {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} load={load}"


# -- command line ----------------------------------------------------------------------------
def cmd_bench(args) -> int:
    import sys

    print(f"activesusp bench ({'full' if args.full else 'quick'}): {machine_line()}", file=sys.stderr)
    t0 = time.perf_counter()
    rows = run_bench(quick=not args.full, progress=lambda m: print(m, file=sys.stderr, flush=True))
    print(format_table(rows))
    print(f"total {time.perf_counter() - t0:.1f} s; times depend on the load (see the load above)", file=sys.stderr)
    return 0


def add_subcommand(subparsers) -> None:
    """Register ``activesusp bench [--full]`` on an argparse sub-parser collection."""
    b = subparsers.add_parser("bench", help="time the three scene kinds on this machine (s per unit strain)")
    b.add_argument("--full", action="store_true", help="also N = 3000 (several minutes)")
    b.set_defaults(func=cmd_bench)
