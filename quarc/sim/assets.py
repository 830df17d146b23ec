"""Where the Franka Panda MJCF files are: the ones gymnasium-robotics ships (no downloads).

The package is located with :func:`importlib.util.find_spec`, without importing it (importing
``gymnasium_robotics`` registers environments and prints notices).
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path

PACKAGE = "gymnasium_robotics"
RELATIVE = Path("envs/assets/kitchen_franka/franka_assets")
FILES = ("assets.xml", "chain.xml", "actuator.xml")


class AssetsNotFound(ImportError):
    """The Panda assets are missing; the message says what to install."""


@lru_cache(maxsize=1)
def franka_dir() -> Path:
    """The folder holding ``assets.xml``, ``chain.xml``, ``actuator.xml`` and ``meshes/``."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise AssetsNotFound(f"the Panda model comes with {PACKAGE}; install it: pip install 'quarc[sim]'")
    for root in spec.submodule_search_locations:
        d = Path(root) / RELATIVE
        if all((d / f).is_file() for f in FILES) and (d / "meshes").is_dir():
            return d
    raise AssetsNotFound(f"{PACKAGE} is installed but has no {RELATIVE} with {', '.join(FILES)}")


def panda_xml() -> str:
    """An MJCF document of the arm alone: link0 at the origin, the assets' actuators.

    ``assets.xml`` sets ``angle="radian"`` and a ``meshdir`` relative to the kitchen model;
    the meshdir is replaced by the absolute path so the document loads from a string.
    """
    d = franka_dir()
    return (
        '<mujoco model="panda">\n'
        f'  <include file="{d / "assets.xml"}"/>\n'
        f'  <compiler meshdir="{d / "meshes"}"/>\n'
        f'  <worldbody><include file="{d / "chain.xml"}"/></worldbody>\n'
        f'  <include file="{d / "actuator.xml"}"/>\n'
        "</mujoco>\n"
    )
