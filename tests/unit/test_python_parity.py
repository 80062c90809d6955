"""Everything the CLI writes can be had from Python: a simulation composed from objects, with
the run-directory observers and metadata, gives a directory that ``activesusp analyze`` reads
like one of ``activesusp run`` (examples/ablation_in_python.py, at a small size)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

import activesusp as asp
from activesusp.analysis.commands import analyze_run
from activesusp.runner import RUN_FILES

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ablation_in_python.py"


def test_every_builtin_interaction_and_flow_is_exported_at_the_top_level():
    from activesusp.plugins import flow_registry, interaction_registry

    exported = {getattr(asp, n) for n in asp.__all__ if isinstance(getattr(asp, n), type)}
    builtins = [reg[n] for reg in (interaction_registry(), flow_registry()) for n in reg.names()]
    builtins = [c for c in builtins if c.__module__.startswith("activesusp.")]
    assert len(builtins) >= 8
    for cls in builtins:
        assert cls in exported, cls


def test_a_python_composed_ablation_writes_a_run_directory_that_analyze_reads(tmp_path):
    spec = importlib.util.spec_from_file_location("ablation_in_python", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "lub_only"
    mod.main([str(out), "--n", "60", "--strain", "0.3"])
    assert set(RUN_FILES) <= {p.name for p in out.iterdir()}
    scene = asp.Scene.load(out / "scene.toml")
    assert list(scene.interactions) == ["stokes_drag", "lubrication", "active_torque"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["n"] == 60 and summary["phi"] == 0.5
    rheo, micro = analyze_run(out, warn=lambda m: None)
    assert rheo["control"]["flow"] == "simple_shear" and rheo["control"]["T_A_rel"] == pytest.approx(20.0)
    assert rheo["rheology"]["eta"]["mean"] > 0 and "stripes" in micro
