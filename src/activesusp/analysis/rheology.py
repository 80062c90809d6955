"""Steady-state rheology of a run directory (MODEL.md section 6; docs/rheology.md).

:func:`summarize` reads ``rheology.csv``, finds the steady window and returns time averages
with error bars of every rheological column::

    {"window":  {"start", "end", "axis", "rows", "method", "columns", "starts", "at_limit"},
     "rheology": {"eta": {"mean", "err", "tau", ...}, "N1": ..., "Psi1": ..., "eta_rot": ...,
                  "omega_mean": ..., "sigma.<part>.<ij>": ..., "<contact>.Z": ...,
                  "<contact>.max_overlap": {..., "max"}, ...},
     "control": {"flow", "rate", "T_A_rel", "T_A", "constant"}}

Steady window: unless ``start`` is given, the MSER rule
(:func:`activesusp.analysis.averaging.steady_start`) is applied to each of the key columns
``eta``, ``N1`` and (when defined) ``eta_rot``, and the window starts at the *latest* of the
three starts (the union of the transients: every key measure is steady in the window; N1
follows the microstructure's anisotropy and may settle later than eta). The window ends at
the last row.

Each entry: ``mean``; ``err`` the standard error of the mean by blocking
(:func:`~activesusp.analysis.averaging.block_average`); ``tau`` the integrated
autocorrelation time in strain units (time units in quiescent flow) implied by ``err``;
``n`` rows, ``n_eff`` effective samples; ``err_acf`` Sokal's windowed-autocorrelation error
bar as a cross-check; ``converged`` whether the blocking plateau has at least 16 blocks
(a short window gives rough error bars). A measure that
is undefined in the window (e.g. ``eta_rot`` without an active torque) has ``mean``,
``err``, ``tau`` NaN and a ``reason``.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np

from .averaging import acf_error, blocking, steady_window

KEY_COLUMNS = ("eta", "N1", "eta_rot")
MEASURES = ("eta", "N1", "Psi1", "eta_rot", "omega_mean", "eta_ext")
_EXTREME = (".max_overlap", ".max_stretch")  # also report the largest value in the window
_CONTACT = (".Z",) + _EXTREME


class TableWarning(UserWarning):
    """A problem :func:`read_table` worked around: a cell that is not a number (read as
    NaN), or a partial or malformed row (dropped). The message names the line and column."""


class SummaryError(ValueError):
    """``summary.json`` exists but is not a JSON object (corrupt or hand-edited)."""


_AXES = ("step", "time", "strain")  # a row without these cannot be placed: dropped
_MAX_CELL_WARNINGS = 5


def read_table(run_dir, warn=None) -> np.ndarray:
    """``rheology.csv`` of a run directory as a structured float64 array (names kept as
    written).

    Tolerant of a run killed while writing: a last row cut short (fewer fields than the
    header, or no final newline) and any row with the wrong number of fields are dropped,
    and a cell that is not a number is read as NaN (a row whose step, time or strain is
    not a number is dropped), each with a :class:`TableWarning` naming the line and column
    (or, given ``warn``, a call ``warn(message)`` instead). Raises FileNotFoundError (no
    file) or ValueError (an empty file, a bad header, or no data rows)."""
    import csv
    import warnings

    def note(msg):
        if warn is None:
            warnings.warn(msg, TableWarning, stacklevel=3)
        else:
            warn(msg)

    p = Path(run_dir) / "rheology.csv"
    if not p.is_file():
        raise FileNotFoundError(f"{run_dir}: no rheology.csv (was output.log_every = 0?)")
    text = p.read_text(errors="replace")
    if not text.strip():
        raise ValueError(f"{p} is empty ({p.stat().st_size} bytes): the run logged no row (killed before its "
                         "first step?); rerun it, or remove rheology.csv to analyze the trajectory only")
    complete = text.endswith(("\n", "\r"))
    lines = list(csv.reader(text.splitlines()))
    header, body = [h.strip() for h in lines[0]], lines[1:]
    numbered = [(k + 2, r) for k, r in enumerate(body) if any(c.strip() for c in r)]
    n_rows = len(numbered)
    if not complete and numbered and numbered[-1][0] == len(lines):
        line, r = numbered.pop()
        note(f"{p} line {line}: the last row is cut short ({len(r)} of {len(header)} fields, no final "
             "newline; the run was killed while writing it?): dropped")
    if len(set(header)) != len(header) or not all(header):
        raise ValueError(f"{p}: the header line has empty or repeated column names; is it a rheology.csv?")
    axes = [header.index(c) for c in _AXES if c in header]
    rows, bad_cells = [], []
    for i, (line, r) in enumerate(numbered):
        if len(r) != len(header):
            last = i == len(numbered) - 1 and len(r) < len(header)
            what = "the last row is cut short" if last else "a malformed row"
            more = " (the run was killed while writing it?)" if last else ""
            note(f"{p} line {line}: {what}: {len(r)} fields, the header has {len(header)}{more}: dropped")
            continue
        try:
            rows.append([float(c) for c in r])
            continue
        except ValueError:
            pass
        vals, bad = [], []
        for j, c in enumerate(r):
            try:
                vals.append(float(c))
            except ValueError:
                vals.append(math.nan)
                bad.append(j)
        if any(j in axes for j in bad):
            j = next(j for j in bad if j in axes)
            note(f"{p} line {line}, column {header[j]}: {r[j]!r} is not a number: row dropped")
            continue
        bad_cells += [(line, header[j], r[j]) for j in bad]
        rows.append(vals)
    for line, col, cell in bad_cells[:_MAX_CELL_WARNINGS]:
        note(f"{p} line {line}, column {col}: {cell!r} is not a number: read as NaN")
    if len(bad_cells) > _MAX_CELL_WARNINGS:
        note(f"{p}: {len(bad_cells) - _MAX_CELL_WARNINGS} more cells are not numbers: read as NaN")
    if not rows:
        why = (f"none of its {n_rows} rows is readable (see the warnings)" if n_rows
               else "the run logged nothing after the header (killed at its start?)")
        raise ValueError(f"{p} holds a header but no data row: {why}; rerun the run, or remove rheology.csv "
                         "to analyze the trajectory only")
    table = np.empty(len(rows), dtype=[(h, np.float64) for h in header])
    data = np.asarray(rows, dtype=np.float64)
    for j, h in enumerate(header):
        table[h] = data[:, j]
    return table


def read_summary(run_dir) -> dict:
    """``run_dir/summary.json`` as a dict ({} when there is none); raises
    :class:`SummaryError` when it is not a JSON object."""
    p = Path(run_dir) / "summary.json"
    if not p.is_file():
        return {}
    try:
        summary = json.loads(p.read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise SummaryError(f"{p} is unreadable (not JSON: {e})") from None
    if not isinstance(summary, dict):
        raise SummaryError(f"{p} is unreadable (a JSON {type(summary).__name__}, not an object)")
    return summary


def _protocol_value(v, strain: float, time: float) -> float:
    from ..protocol import to_protocol

    return float(to_protocol(v)(strain, time))


def control(run_dir, points=((0.0, 0.0),)) -> dict:
    """The control parameters of a run from its ``scene.toml``: flow kind, signed ``rate``,
    relative torque ``T_A_rel`` = T~_A (signed, relative to the signed rate) and the torque
    ``T_A`` = T_A,z (force x a, simulation units; 0 without active_torque), evaluated at the
    last of ``points`` ((strain, time) pairs, e.g. the ends of the steady window); a protocol
    is evaluated at each point and ``constant`` is False when the values differ (None, with
    NaN values, when the directory has no scene.toml)."""
    from ..units import relative_from_torque, torque_from_relative

    p = Path(run_dir) / "scene.toml"
    if not p.is_file():
        return {"flow": None, "rate": math.nan, "T_A_rel": math.nan, "T_A": math.nan, "constant": None}
    data = tomllib.loads(p.read_text())
    flow = data.get("flow", {})
    kind = flow.get("kind", "simple_shear")
    rate_spec = flow.get("rate", 0.0 if kind == "quiescent" else 1.0)
    rates = [_protocol_value(rate_spec, s, t) for s, t in points]
    inter = data.get("interactions", {}).get("active_torque")
    if inter is None:
        tabs = [0.0 for _ in points]
        trel = [0.0 if r != 0.0 else math.nan for r in rates]
    elif "torque_abs" in inter:
        tabs = [_protocol_value(inter["torque_abs"], s, t) for s, t in points]
        trel = [relative_from_torque(tq, r) for tq, r in zip(tabs, rates)]
    else:
        trel = [_protocol_value(inter.get("torque", 0.0), s, t) for s, t in points]
        tabs = [torque_from_relative(tq, r) for tq, r in zip(trel, rates)]
    const = len(set(rates)) == 1 and len(set(tabs)) == 1
    return {"flow": kind, "rate": rates[-1], "T_A_rel": trel[-1], "T_A": tabs[-1], "constant": bool(const)}


def _nan_entry(reason: str) -> dict:
    return {"mean": math.nan, "err": math.nan, "tau": math.nan, "n": 0, "reason": reason}


def average(y, spacing: float = 1.0) -> dict:
    """Time average of one series: mean, err (blocking), tau (strain units = samples x
    ``spacing``), n, n_eff, err_acf (Sokal), converged."""
    y = np.asarray(y, dtype=np.float64)
    y = y[np.isfinite(y)]
    b = blocking(y)
    ea, _ = acf_error(y)
    return {"mean": b.mean, "err": b.err, "tau": b.tau * spacing, "n": int(b.n), "n_eff": b.n_eff,
            "err_acf": ea, "converged": bool(b.converged)}


def _columns(names) -> list[str]:
    cols = [c for c in MEASURES if c in names]
    cols += [c for c in names if c.startswith("sigma.")]
    cols += [c for c in names if c.endswith(_CONTACT) and c not in cols]
    return cols


def _missing_reason(name: str, names) -> str:
    if name in ("eta", "N1", "Psi1", "eta_rot", "omega_mean") and not any(c.startswith("sigma.") for c in names):
        return "not in rheology.csv (the run had output.stress = false)"
    return "not in rheology.csv"


def _undefined_reason(name: str, table, sel, ctrl) -> str:
    if name == "eta_rot":
        tz = table["active_torque.torque_z"][sel] if "active_torque.torque_z" in table.dtype.names else None
        if tz is None or not np.any(np.nan_to_num(tz) != 0.0):
            return "no active torque (T_A = 0): eta_rot is undefined (MODEL.md section 6)"
        return "<Omega_z> - Omega_inf = 0 in the window: eta_rot is undefined"
    if name in ("eta",) and ctrl.get("flow") not in (None, "simple_shear"):
        return f"no shear viscosity in {ctrl.get('flow')} flow"
    if name in ("Psi1", "eta") and ctrl.get("rate") == 0.0:
        return "the flow rate is zero"
    return "NaN throughout the window"


def summarize(run_dir, start: float | None = None, columns=KEY_COLUMNS, warn=None) -> dict:
    """Steady-state averages with error bars of the rheology of a run directory.

    ``start``: first strain of the steady window (None: detected by MSER on each of
    ``columns`` that is defined, the latest start wins). See the module docstring for the
    returned dict. Raises FileNotFoundError (no rheology.csv) or ValueError (an empty
    table, or ``start`` after the last row); what :func:`read_table` works around (a cut
    last row, a cell that is not a number) is a TableWarning, or ``warn(message)``."""
    table = read_table(run_dir, warn=warn)
    names = table.dtype.names
    strain = table["strain"] if "strain" in names else None
    if strain is not None and np.nanmax(strain) > 0:
        axis, x = "strain", strain
    else:
        axis, x = "time", table["time"]
    x = np.asarray(x, dtype=np.float64)
    starts, at_limit = {}, {}
    if start is None:
        for c in columns:
            if c in names and np.any(np.isfinite(table[c])):
                w = steady_window(x, table[c])
                starts[c], at_limit[c] = w.start, w.at_limit
        s0 = max(starts.values()) if starts else float(x[0])
        method = ("MSER (White 1997) on " + ", ".join(starts) + "; latest start") if starts else "whole run"
    else:
        s0 = float(start)
        method = "given"
    tol = 1e-9 * max(1.0, abs(float(np.nanmax(x))))
    sel = x >= s0 - tol
    if not np.any(sel):
        raise ValueError(f"{run_dir}: the steady window start {s0:g} is after the last row ({axis} "
                         f"{np.nanmax(x):g}); give a smaller start")
    xs = x[sel]
    spacing = float(np.mean(np.diff(xs))) if xs.size > 1 else math.nan
    s1 = float(xs[-1])
    tcol = table["time"][sel] if "time" in names else np.zeros(xs.size)
    scol = strain[sel] if strain is not None else np.zeros(xs.size)
    ctrl = control(run_dir, ((float(scol[0]), float(tcol[0])), (float(scol[-1]), float(tcol[-1]))))
    out = {}
    for c in _columns(names):
        y = np.asarray(table[c][sel], dtype=np.float64)
        if not np.any(np.isfinite(y)):
            out[c] = _nan_entry(_undefined_reason(c, table, sel, ctrl))
            continue
        e = average(y, spacing)
        if c.endswith(_EXTREME):
            e["max"] = float(np.nanmax(y))
        out[c] = e
    for c in ("eta", "N1", "Psi1", "eta_rot", "omega_mean"):
        if c not in out:
            out[c] = _nan_entry(_missing_reason(c, names))
    window = {"start": float(xs[0]), "end": s1, "axis": axis, "rows": int(sel.sum()), "method": method,
              "columns": list(starts), "starts": starts, "at_limit": at_limit}
    return {"window": window, "rheology": out, "control": ctrl}


# ------------------------------------------------------------------------------------------
def _clean(obj):
    from ..observe.common import json_safe

    return json_safe(obj)


def _deep_merge(old: dict, new: dict) -> dict:
    out = dict(old)
    for k, v in new.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def write_summary(run_dir, data: dict) -> dict:
    """Merge ``data`` (a :func:`summarize` dict) into ``run_dir/summary.json`` and return the
    merged dict. Existing keys are kept (nested dicts are merged, a key present in both is
    replaced by ``data``'s); NaN/inf are written as null (strict JSON). Atomic: a temporary
    file in the same directory, then ``os.replace``. Raises :class:`SummaryError` (and
    writes nothing) when the existing summary.json is unreadable."""
    from ..observe.common import write_text_atomic

    p = Path(run_dir) / "summary.json"
    summary = read_summary(run_dir)
    merged = _deep_merge(summary, _clean(data))
    write_text_atomic(p, json.dumps(merged, indent=2, allow_nan=False))
    return merged


def _num(v, fmt="{:.5g}") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(v)


def format_table(data: dict) -> str:
    """A printable table of a :func:`summarize` dict: measure, mean +- err, tau, n_eff."""
    w, ctrl = data["window"], data.get("control", {})
    lines = [f"steady window: {w['axis']} {_num(w['start'], '{:.4g}')} .. {_num(w['end'], '{:.4g}')} "
             f"({w['rows']} rows; {w['method']})"]
    if any(w.get("at_limit", {}).values()):
        late = ", ".join(k for k, v in w["at_limit"].items() if v)
        lines.append(f"  warning: the steady start of {late} hit the MSER limit (half the run): "
                     "the run may be too short to be steady")
    if ctrl:
        lines.append(f"flow {ctrl.get('flow')}, rate {_num(ctrl.get('rate'))}, T~_A {_num(ctrl.get('T_A_rel'))}, "
                     f"T_A,z {_num(ctrl.get('T_A'))}" + (" (varies in window)" if ctrl.get("constant") is False else ""))
    lines.append(f"  {'measure':<28s} {'mean':>12s} {'err':>10s} {'tau':>9s} {'n_eff':>7s}")
    for k, e in data["rheology"].items():
        if "reason" in e:
            lines.append(f"  {k:<28s} {'-':>12s} {'':>10s} {'':>9s} {'':>7s}  ({e['reason']})")
            continue
        extra = f"  max {_num(e['max'])}" if "max" in e else ""
        flag = "" if e.get("converged", True) else "  (few blocks: rough err, run longer)"
        lines.append(f"  {k:<28s} {_num(e['mean'], '{:12.5g}')} {_num(e['err'], '{:10.2g}')} "
                     f"{_num(e['tau'], '{:9.3g}')} {_num(e.get('n_eff'), '{:7.1f}')}{extra}{flag}")
    return "\n".join(lines)


def analyze(run_dir, start: float | None = None, write: bool = True) -> tuple[dict, str]:
    """``summarize`` + ``write_summary`` (when ``write``) + ``format_table``: what
    ``activesusp analyze DIR`` does for the rheology. Returns ``(data, table_text)``."""
    data = summarize(run_dir, start=start)
    if write:
        write_summary(run_dir, data)
    return data, format_table(data)


__all__ = ["summarize", "write_summary", "format_table", "analyze", "average", "control", "read_table",
           "read_summary", "TableWarning", "SummaryError", "KEY_COLUMNS"]
