"""Every scene key of every built-in spec is documented in docs/scenes.md."""

from pathlib import Path

import attrs
import pytest

from activesusp.plugins import flow_registry, interaction_registry
from activesusp.scene import OutputSpec, RunSpec, SystemSpec

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "scenes.md").read_text()


def _section(title):
    start = DOC.index(title)
    nxt = DOC.find("\n## ", start + 1)
    nxt3 = DOC.find("\n### ", start + 1)
    ends = [e for e in (nxt, nxt3) if e > 0]
    return DOC[start: min(ends) if ends else len(DOC)]


@pytest.mark.parametrize("spec, title", [(SystemSpec, "## `[system]`"), (RunSpec, "## `[run]`"), (OutputSpec, "## `[output]`")])
def test_core_tables_documented(spec, title):
    sec = _section(title)
    for f in attrs.fields(spec):
        assert f"`{f.name}`" in sec, f"docs/scenes.md {title} lacks `{f.name}`"


def test_builtin_interactions_documented():
    for name in interaction_registry().names():
        if not interaction_registry()[name].__module__.startswith("activesusp."):
            continue  # third-party plugins document themselves
        assert f"`{name}`" in DOC, f"docs/scenes.md lacks interaction `{name}`"
        for f in attrs.fields(interaction_registry()[name].Spec):
            assert f"`{f.name}`" in DOC, f"docs/scenes.md lacks `{name}.{f.name}`"


def test_flows_documented():
    for name in flow_registry().names():
        assert f"`{name}`" in _section("## `[flow]`")


def test_every_interaction_hook_is_in_the_plugin_table():
    """docs/plugins.md lists every hook the core may call on an Interaction (and nothing else)."""
    import re

    from activesusp.interactions import Interaction

    text = (ROOT / "docs" / "plugins.md").read_text()
    rows = re.findall(r"^\| `([a-z_]+)\(", text, flags=re.M) + re.findall(r"/ `([a-z_]+)\(", text)
    hooks = {n for n, v in vars(Interaction).items() if callable(v) and not n.startswith("_") and n != "Spec"}
    hooks |= {"declaration_errors"}
    assert hooks == set(rows), (hooks - set(rows), set(rows) - hooks)
