"""``activesusp bench``: the rows of a tiny run are complete and positive (never a time bound)."""

import argparse
import math

from activesusp.bench import CASES, add_subcommand, format_table, run_bench


def test_run_bench_tiny_has_every_case_with_positive_finite_numbers():
    rows = run_bench(n=60, strain=0.01, seconds=5.0)
    assert [r["case"] for r in rows] == [name for name, _ in CASES]
    solvers = {r["case"]: r["solver"] for r in rows}
    assert solvers["drag+torque"] == solvers["contact"] == "DiagonalSolver"
    assert solvers["full"] != "DiagonalSolver"
    steps = {r["case"]: r["step"] for r in rows}
    assert steps == {"drag+torque": "generic", "contact": "fused", "full": "fused"}
    for r in rows:
        assert r["n"] == 60
        assert r["steps"] > 0
        for key in ("strain", "steps_per_strain", "s_per_strain", "ms_per_step"):
            assert math.isfinite(r[key]) and r[key] > 0, (r["case"], key, r[key])
    table = format_table(rows)
    lines = table.splitlines()
    assert len(lines) == 2 + len(rows)
    assert "s/strain" in lines[0] and "steps/strain" in lines[0]
    for name, _ in CASES:
        assert any(line.startswith(name) for line in lines[2:])


def test_bench_subcommand_is_registered():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command", required=True)
    add_subcommand(sub)
    args = p.parse_args(["bench", "--full"])
    assert args.full and callable(args.func)
    assert not p.parse_args(["bench"]).full
