"""Scenes: the whole description of a run, as TOML or as Python objects.

A scene has five tables (``docs/scenes.md`` lists every key)::

    [system]                      # the particles
    n = 500
    phi = 0.5
    radii = [1.0]                 # [1.0, 1.4] with fractions = [0.5, 0.5]: bidisperse
    seed = 1
    [flow]
    kind = "simple_shear"         # a registered Flow
    rate = 1.0                    # signed; or a protocol table
    [interactions.stokes_drag]    # one table per registered Interaction, in order
    [interactions.active_torque]
    torque = 20.0
    [run]
    strain = 10.0
    [output]
    log_every = 0.05

Parsing is strict: an unknown table or key, a value of the wrong type or out of range
raises :class:`SceneError` naming the dotted field and the fix, before any work starts.
:meth:`Scene.to_toml` writes the resolved scene (every default filled in) and
``Scene.from_toml(scene.to_toml())`` gives back an equal scene.
"""

from __future__ import annotations

import math
import tomllib
import typing
from pathlib import Path
from typing import Any

import attrs
import numpy as np
import tomli_w

from ._validators import non_negative as _nonneg
from ._validators import positive as _pos
from ._validators import positive_int as _pos_int
from .integrate import IntegratorSpec
from .plugins import UnknownPluginError, flow_registry, interaction_registry
from .protocol import Protocol


from .errors import SceneError  # noqa: E402,F401 (re-exported)


@attrs.frozen
class SystemSpec:
    """The particles.

    n : number of particles; phi : area fraction sum(pi a^2)/A; radii/fractions: discrete
    size distribution by number (radii in units of the reference radius a = 1); seed: random
    seed of the initial configuration; aspect: Lx/Ly; initial: a run directory whose final
    checkpoint is the initial state (then n, phi, radii are taken from it); packing: how the
    random state is made, "relax" (default), "rsa" (random sequential addition) or "compress"
    (from a dilute state; :meth:`State.random`).
    """

    n: int = attrs.field(default=500, validator=_pos_int)
    phi: float = attrs.field(default=0.5, validator=_pos)
    radii: tuple = attrs.field(default=(1.0,), converter=lambda v: tuple(float(x) for x in v))
    fractions: tuple = attrs.field(default=(), converter=lambda v: tuple(float(x) for x in v))
    seed: int = 0
    aspect: float = attrs.field(default=1.0, validator=_pos)
    initial: str = ""
    packing: str = attrs.field(default="relax", validator=attrs.validators.in_(("relax", "rsa", "compress")))

    def __attrs_post_init__(self):
        from .state import PHI_RCP_2D

        if not self.initial and not self.phi < PHI_RCP_2D:
            raise ValueError(
                f"phi={self.phi} is not below random close packing in 2D ({PHI_RCP_2D}): random "
                f"configurations cannot be built; choose phi < {PHI_RCP_2D}"
            )
        if not self.radii or not all(r > 0 and math.isfinite(r) for r in self.radii):
            raise ValueError(f"radii={list(self.radii)} must be positive finite numbers (units of a)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} must be a non-negative integer")
        if self.fractions and len(self.fractions) != len(self.radii):
            raise ValueError("fractions must give one number fraction per radius")


@attrs.frozen
class RunSpec:
    """How long and how: strain (or time, for quiescent flow), step control, solver."""

    strain: float | None = attrs.field(default=None)
    time: float | None = attrs.field(default=None)
    integrator: str = "pc"
    dt: float | None = None
    max_displacement: float = 1e-2
    dt_min: float = 1e-8
    dt_max: float = 0.05
    slip_bound: bool = True
    solver: str = attrs.field(default="auto", validator=attrs.validators.in_(("auto", "diagonal", "direct", "cg")))
    skin: float | None = attrs.field(default=None, validator=attrs.validators.optional(_pos))
    max_overlap: float = attrs.field(default=0.1, validator=_pos)

    def __attrs_post_init__(self):
        for name in ("strain", "time"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name}={v} must be a positive number")
        if self.strain is None and self.time is None:
            raise ValueError("give strain (or time, for quiescent flow)")
        if self.strain is not None and self.time is not None:
            raise ValueError(f"strain={self.strain} and time={self.time}: give one target, run.strain or run.time")
        self.integrator_spec()  # validates the step control

    def integrator_spec(self) -> IntegratorSpec:
        return IntegratorSpec(integrator=self.integrator, dt=self.dt, max_displacement=self.max_displacement,
                              dt_min=self.dt_min, dt_max=self.dt_max, slip_bound=self.slip_bound)


@attrs.frozen
class OutputSpec:
    """Output intervals in strain units (time units in quiescent flow); 0 disables.
    ``stress``: log the stress tensor and the rheological measures in rheology.csv (one extra
    solve per logged row)."""

    log_every: float = attrs.field(default=0.05, validator=_nonneg)
    trajectory_every: float = attrs.field(default=0.5, validator=_nonneg)
    checkpoint_every: float = attrs.field(default=5.0, validator=_nonneg)
    snapshot: bool = True
    stress: bool = True


@attrs.frozen
class FlowSpec:
    kind: str
    params: Any  # the flow plugin's own spec


@attrs.frozen
class Scene:
    system: SystemSpec = attrs.field(factory=SystemSpec)
    flow: FlowSpec = attrs.field(factory=lambda: _structure_flow({"kind": "simple_shear"}, "flow"))
    interactions: dict = attrs.field(factory=dict)  # name -> plugin spec, in order
    run: RunSpec = attrs.field(factory=lambda: RunSpec(strain=10.0))
    output: OutputSpec = attrs.field(factory=OutputSpec)

    # ----------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict) -> "Scene":
        if not isinstance(data, dict):
            raise SceneError("a scene must be a TOML table")
        allowed = {"system", "flow", "interactions", "run", "output"}
        for k in data:
            if k not in allowed:
                raise SceneError(f"unknown table [{k}]; a scene has [{'], ['.join(sorted(allowed))}]")
        system = structure(SystemSpec, data.get("system", {}), "system")
        flow = _structure_flow(data.get("flow", {"kind": "simple_shear"}), "flow")
        inter_data = data.get("interactions", {})
        if not isinstance(inter_data, dict):
            raise SceneError("[interactions] must be a table of tables, one per plugin name")
        reg = interaction_registry()
        interactions = {}
        for name, params in inter_data.items():
            try:
                plugin = reg[name]
            except UnknownPluginError as e:
                raise SceneError(f"interactions.{name}: {e}") from None
            interactions[name] = structure(plugin.Spec, params, f"interactions.{name}")
        if not interactions:
            raise SceneError("[interactions] is empty: list at least interactions.stokes_drag")
        run = structure(RunSpec, data.get("run", {}), "run")
        output = structure(OutputSpec, data.get("output", {}), "output")
        return cls(system=system, flow=flow, interactions=interactions, run=run, output=output)

    @classmethod
    def from_toml(cls, text: str) -> "Scene":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"the scene is not valid TOML: {e}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, path, overrides=()) -> "Scene":
        p = Path(path)
        if p.is_dir():
            raise SceneError(f"scene '{path}' is a directory; give a scene .toml file (a run directory keeps its "
                             "scene in DIR/scene.toml; 'activesusp resume DIR' continues a run)")
        if not p.is_file():
            raise SceneError(f"scene file '{path}' does not exist")
        try:
            data = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"{path} is not valid TOML: {e}") from None
        apply_overrides(data, overrides)
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        return {
            "system": unstructure(self.system),
            "flow": {"kind": self.flow.kind, **unstructure(self.flow.params)},
            "interactions": {k: unstructure(v) for k, v in self.interactions.items()},
            "run": unstructure(self.run),
            "output": unstructure(self.output),
        }

    @classmethod
    def of_simulation(cls, sim, seed: int = 0, strain: float | None = None) -> "Scene":
        """The scene of a simulation composed in Python: its flow and interactions (their
        specs, every parameter), the integrator, and ``system`` = its N, the area fraction
        and ``seed`` (descriptive: the particles themselves are the run's checkpoint). What
        ``activesusp analyze`` and ``resume`` read from a run directory's scene.toml."""
        st = sim.state
        radii = sorted({float(r) for r in st.radius})
        data = {
            "system": {"n": int(st.n), "phi": float(f"{st.area_fraction:.12g}"), "radii": radii, "seed": int(seed)},
            "flow": {"kind": sim.flow.name, **unstructure(sim.flow.spec)},
            "interactions": {i.name: unstructure(i.spec) for i in sim.interactions},
            "run": {k: v for k, v in {"strain": strain if strain is not None else float(st.strain) or None,
                                      "integrator": sim.integrator.integrator, "dt": sim.integrator.dt,
                                      "max_displacement": sim.integrator.max_displacement,
                                      "slip_bound": sim.integrator.slip_bound,
                                      "skin": sim.skin}.items() if v is not None},
        }
        if len(radii) > 1:
            counts = [int(np.sum(st.radius == r)) for r in radii]
            data["system"]["fractions"] = [c / st.n for c in counts]
        return cls.from_dict(data)

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def with_overrides(self, overrides) -> "Scene":
        data = self.to_dict()
        apply_overrides(data, overrides)
        return Scene.from_dict(data)

    # building objects -------------------------------------------------------------------
    def build_flow(self):
        return flow_registry()[self.flow.kind](self.flow.params)

    def build_interactions(self):
        reg = interaction_registry()
        return [reg[name](spec) for name, spec in self.interactions.items()]

    def build_state(self):
        from .state import State

        s = self.system
        if s.initial:
            return load_final_state(s.initial)
        return State.random(s.n, s.phi, radii=s.radii, fractions=s.fractions or None, seed=s.seed, aspect=s.aspect,
                            packing=s.packing)

    def build_simulation(self, observers=(), state=None):
        from .simulation import Simulation

        state = self.build_state() if state is None else state
        r = self.run
        try:
            sim = Simulation(state, self.build_flow(), self.build_interactions(), integrator=r.integrator_spec(),
                             solver=r.solver, observers=observers, skin=r.skin, max_overlap=r.max_overlap)
            sim.check_target(strain=r.strain, time=r.time if r.strain is None else None)
        except ValueError as e:  # a combination the parts accept alone (the messages name the keys)
            raise SceneError(str(e)) from None
        return sim


def _structure_flow(data, path):
    if not isinstance(data, dict):
        raise SceneError(f"[{path}] must be a table")
    data = dict(data)
    kind = data.pop("kind", "simple_shear")
    try:
        plugin = flow_registry()[kind]
    except UnknownPluginError as e:
        raise SceneError(f"{path}.kind: {e}") from None
    return FlowSpec(kind=kind, params=structure(plugin.Spec, data, path))


# ------------------------------------------------------------------------------------------
def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value, tp, path):
    """Check/convert a TOML value against a field annotation."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        args = typing.get_args(tp)
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, path)
            except SceneError as e:
                errors.append(str(e))
        raise SceneError(errors[0] if errors else f"{path}: invalid value {value!r}")
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{path} must be a number, got {value!r} ({type(value).__name__})")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{path} must be an integer, got {value!r} ({type(value).__name__})")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(f"{path} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise SceneError(f"{path} must be a string, got {value!r}")
        return value
    if tp is tuple or origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise SceneError(f"{path} must be a list, got {value!r}")
        return tuple(_coerce(v, float, f"{path}[{k}]") for k, v in enumerate(value))
    if tp is Protocol:
        if isinstance(value, bool) or not isinstance(value, (int, float, dict, Protocol)):
            raise SceneError(f"{path} must be a number or a protocol table {{of, kind, at, values}}, got {value!r}")
        from .protocol import to_protocol

        try:
            to_protocol(value)  # checked here, so the error names the key
        except (ValueError, TypeError) as e:
            raise SceneError(f"{path}: {e}") from None
        return value
    return value


def structure(cls, data, path: str):
    """Build the attrs spec ``cls`` from a TOML table, with errors naming ``path``."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SceneError(f"[{path}] must be a table, got {data!r}")
    attrs.resolve_types(cls)
    fields = {f.name: f for f in attrs.fields(cls)}
    for k in data:
        if k not in fields:
            allowed = ", ".join(fields) or "(none)"
            raise SceneError(f"unknown key {path}.{k}; allowed keys: {allowed}")
    kwargs = {k: _coerce(v, fields[k].type, f"{path}.{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as e:
        raise SceneError(_field_error(e, path, fields)) from None


def _field_error(e: Exception, path: str, fields=()) -> str:
    """One readable line for a spec's validation error: attrs' own validators (``in_``) carry
    (message, Attribute, options, value) in their args; our messages may already name the
    table (no doubled prefix)."""
    if len(e.args) == 4 and isinstance(e.args[1], attrs.Attribute):
        _, att, options, value = e.args
        return f"{path}.{att.name}={value!r} must be one of {', '.join(repr(o) for o in options)}"
    msg = str(e)
    if msg.startswith((f"{path}:", f"{path}.")):
        return msg
    if any(msg.startswith(f"{name}=") for name in fields):  # "radii=[nan] must be ..." names its field
        return f"{path}.{msg}"
    return f"{path}: {msg}"


def _plain(v):
    if isinstance(v, Protocol):
        return v.to_toml()
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def unstructure(spec) -> dict:
    out = {}
    for f in attrs.fields(type(spec)):
        v = getattr(spec, f.name)
        if v is None:
            continue
        out[f.name] = _plain(v)
    return out


def parse_override(item: str) -> tuple[list[str], Any]:
    if "=" not in item:
        raise SceneError(f"--set {item!r}: expected KEY.PATH=VALUE, e.g. run.strain=5")
    key, raw = item.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise SceneError(f"--set {item!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word: a string
    return parts, value


def apply_overrides(data: dict, overrides) -> dict:
    for item in overrides:
        parts, value = parse_override(item) if isinstance(item, str) else item
        d = data
        for p in parts[:-1]:
            nxt = d.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise SceneError(f"--set {'.'.join(parts)}: '{p}' is not a table")
            d = nxt
        d[parts[-1]] = value
    return data


def load_final_state(run_dir):
    from .observe.checkpoint import load_checkpoint

    p = Path(run_dir) / "checkpoint.npz"
    if not p.is_file():
        raise SceneError(f"system.initial='{run_dir}': no checkpoint.npz there; give a finished run directory")
    state, _ = load_checkpoint(p)
    return state


def demo_scene_text() -> str:
    """The built-in demo scene (``activesusp demo``) as TOML text."""
    from importlib import resources

    return resources.files("activesusp").joinpath("scenes/demo.toml").read_text()
