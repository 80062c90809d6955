"""Plugin discovery and registration (pluggy). Discovery only: nothing here runs per step."""

from __future__ import annotations

import functools

import pluggy

from . import hookspecs


class UnknownPluginError(KeyError):
    def __str__(self):
        return str(self.args[0])


class Registry:
    """A typed name -> class registry handed to ``activesusp_register_*`` hooks."""

    def __init__(self, kind: str, base: type):
        self.kind = kind
        self.base = base
        self._items: dict[str, type] = {}
        self._origin: dict[str, str] = {}

    def add(self, cls: type, origin: str = "") -> type:
        if not (isinstance(cls, type) and issubclass(cls, self.base)):
            raise TypeError(f"{cls!r} is not a subclass of {self.base.__name__}")
        name = getattr(cls, "name", None)
        if not isinstance(name, str) or not name.isidentifier():
            raise TypeError(f"{cls.__name__}.name must be an identifier string, got {name!r}")
        problems = getattr(cls, "declaration_errors", lambda: [])()
        if problems:
            raise TypeError("; ".join(problems))
        if name in self._items and self._items[name] is not cls:
            raise ValueError(f"{self.kind} '{name}' registered twice ({self._items[name]!r} and {cls!r})")
        self._items[name] = cls
        return cls

    def __getitem__(self, name: str) -> type:
        try:
            return self._items[name]
        except KeyError:
            known = ", ".join(sorted(self._items)) or "none"
            raise UnknownPluginError(
                f"unknown {self.kind} '{name}'; registered: {known}. A third-party plugin must be "
                "installed (pip install ...) so that its 'activesusp' entry point is found"
            ) from None

    def __contains__(self, name) -> bool:
        return name in self._items

    def __iter__(self):
        return iter(sorted(self._items))

    def names(self) -> list[str]:
        return sorted(self._items)


def make_plugin_manager(load_entrypoints: bool = True) -> pluggy.PluginManager:
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    from . import builtin_plugins

    pm.register(builtin_plugins, name="builtins")
    if load_entrypoints:
        pm.load_setuptools_entrypoints(hookspecs.PROJECT)
    pm.check_pending()
    return pm


@functools.lru_cache(maxsize=1)
def registries() -> tuple[Registry, Registry]:
    """(interactions, flows) registries, built once per process."""
    from .flows import Flow
    from .interactions import Interaction

    pm = make_plugin_manager()
    inter = Registry("interaction", Interaction)
    flows = Registry("flow", Flow)
    pm.hook.activesusp_register_interactions(registry=inter)
    pm.hook.activesusp_register_flows(registry=flows)
    return inter, flows


def interaction_registry() -> Registry:
    return registries()[0]


def flow_registry() -> Registry:
    return registries()[1]
