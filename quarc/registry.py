"""One plugin registry for everything quarc looks up by name: planners, model backends, worlds,
task suites and command modules.

A :class:`Registry` maps a name to an object, or to a ``"module:attr"`` string imported the first
time the name is used, so that a lower layer can find an upper one (the symbolic world's
registry finds the MuJoCo world) without importing it. Plugins of other packages add names
through an entry-point group (``[project.entry-points."quarc.planners"]`` in their
``pyproject.toml``); names registered in code win over entry points of the same name. An
unknown name raises :class:`~quarc.errors.UnknownNameError` with "did you mean".

::

    PLANNERS = Registry("planner", group="quarc.planners")
    PLANNERS.register("oracle", "quarc.planners.oracle:OraclePlanner", description="...")
    PLANNERS.load("oracle")            # the class, imported now
    PLANNERS.create("oracle", **opts)  # the class, called
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import threading
from dataclasses import dataclass, field
from importlib import import_module, metadata
from typing import Any

from quarc.errors import QuarcError, UnknownNameError


class PluginError(QuarcError):
    """A registered name whose target cannot be imported (a missing extra, a wrong ``module:attr``)."""


def resolve(target: str) -> Any:
    """The object ``"module:attr"`` names (``attr`` may be dotted: ``"pkg.mod:Class.method"``)."""
    mod, sep, attr = target.partition(":")
    if not sep or not mod or not attr:
        raise ValueError(f"a plugin target is 'module:attr', not {target!r}")
    obj = import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


@dataclass
class Entry:
    """One registered name: its target (an object, or ``"module:attr"`` until loaded) and metadata."""

    name: str
    target: Any
    meta: dict = field(default_factory=dict)
    origin: str = "code"  # "code" (register) or "entry point <group>"

    @property
    def description(self) -> str:
        return str(self.meta.get("description", ""))

    @property
    def loaded(self) -> bool:
        return not isinstance(self.target, str)

    def load(self, kind: str = "plugin") -> Any:
        if isinstance(self.target, str):
            try:
                self.target = resolve(self.target)
            except (ImportError, AttributeError, ValueError) as e:
                raise PluginError(f"the {kind} {self.name!r} is not available: {e} (from {self.target}; is the "
                                  "extra that provides it installed?)") from e
        return self.target


_PLUGINS_LOCK = threading.RLock()


class Registry:
    """Names of one kind (``kind`` is used in messages: "unknown planner 'x'")."""

    def __init__(self, kind: str, group: str | None = None, check: Callable[[str, Any], str | None] | None = None):
        """``check(name, obj)``, when given, is asked about every object loaded: what is wrong with
        it (a :class:`PluginError` then), or None."""
        self.kind = kind
        self.group = group
        self.check = check
        self._entries: dict[str, Entry] = {}
        self._plugins_loaded = group is None

    def register(self, name: str, target: str | Callable | Any, **meta) -> Entry:
        """Add (or replace) ``name``; ``target`` is the object or ``"module:attr"``; ``meta`` is free-form."""
        if not name or not isinstance(name, str):
            raise ValueError(f"a {self.kind} name must be a non-empty string")
        if isinstance(target, str) and ":" not in target:
            raise ValueError(f"a {self.kind} target is an object or 'module:attr', not {target!r}")
        entry = Entry(name, target, dict(meta))
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove ``name`` (no error if it is not registered)."""
        self._entries.pop(name, None)

    def _load_plugins(self) -> None:
        if self._plugins_loaded:
            return
        with _PLUGINS_LOCK:  # episodes in threads look names up at once: none may see a half-read group
            if self._plugins_loaded:
                return
            for ep in metadata.entry_points(group=self.group):
                if ep.name not in self._entries:
                    self._entries[ep.name] = Entry(ep.name, ep.value, {"description": f"plugin from {ep.value}"},
                                                   f"entry point {self.group}")
            self._plugins_loaded = True

    def refresh_plugins(self) -> None:
        """Forget the names found through the entry-point group, to read it again at the next look-up
        (after a plugin was installed into, or removed from, the running interpreter's environment)."""
        if self.group is None:
            return
        with _PLUGINS_LOCK:
            for name in [n for n, e in self._entries.items() if e.origin != "code"]:
                del self._entries[name]
            self._plugins_loaded = False

    def names(self) -> list[str]:
        self._load_plugins()
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        return [self._entries[n] for n in self.names()]

    def __contains__(self, name: object) -> bool:
        self._load_plugins()
        return name in self._entries

    def entry(self, name: str) -> Entry:
        """The entry of ``name``; :class:`UnknownNameError` (with "did you mean") if there is none."""
        self._load_plugins()
        if name not in self._entries:
            raise UnknownNameError(self.kind, name, self._entries)
        return self._entries[name]

    def load(self, name: str) -> Any:
        """The object registered as ``name``, imported now if it was given as a string."""
        obj = self.entry(name).load(self.kind)
        if self.check is not None:
            wrong = self.check(name, obj)
            if wrong:
                raise PluginError(f"the {self.kind} {name!r} {wrong}")
        return obj

    def create(self, name: str, *args, **kwargs) -> Any:
        """``load(name)(*args, **kwargs)``."""
        return self.load(name)(*args, **kwargs)

    def create_for_run(self, name: str, settings: Mapping[str, Any], *args, **kwargs) -> Any:
        """``create(name, *args, **kwargs)`` plus those of a run's ``settings`` that the target
        declares in its ``run_settings`` attribute (the others are not its business)."""
        target = self.load(name)
        taken = {k: settings[k] for k in getattr(target, "run_settings", ()) if k in settings}
        return target(*args, **taken, **kwargs)
