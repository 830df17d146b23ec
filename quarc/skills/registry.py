"""The MuJoCo implementation of each kind of skill: the module of this package that says
``SKILL = <kind>`` (``move_to_red_bowl`` -> :mod:`quarc.skills.move_to_bowl`)."""

from __future__ import annotations

import pkgutil
from functools import lru_cache
from importlib import import_module
from types import ModuleType

import quarc.skills as _package


@lru_cache(maxsize=None)
def implementations() -> dict[str, ModuleType]:
    """Every skill module, by the kind it implements (found once)."""
    out: dict[str, ModuleType] = {}
    for m in sorted(pkgutil.iter_modules(_package.__path__), key=lambda m: m.name):
        module = import_module(f"{_package.__name__}.{m.name}")
        kind = getattr(module, "SKILL", None)
        if kind is None:
            continue
        if kind in out:
            raise RuntimeError(f"two MuJoCo implementations of {kind!r}: {out[kind].__name__} and {module.__name__}")
        out[kind] = module
    return out


def implementation(kind: str) -> ModuleType:
    """The module that runs skills of ``kind`` (with ``run(ctx, situation, course)``)."""
    return implementations()[kind]
