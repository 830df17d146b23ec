"""Colour names of the task files (matplotlib's named colours, which are the CSS4 names) to RGBA.

Pillow's CSS colour table is used (the 148 CSS4 names, identical to matplotlib's ``CSS4_COLORS``);
``#rrggbb`` strings work too. The task readers refuse a code outside these
(:func:`quarc.tasks.colors.colorcode_problem`); one that reaches here anyway renders mid grey.
"""

from __future__ import annotations

from functools import lru_cache

FALLBACK = (0.5, 0.5, 0.5, 1.0)


@lru_cache(maxsize=None)
def rgba_tuple(name: str) -> tuple[float, float, float, float]:
    from PIL import ImageColor  # Pillow's colour names: only when a scene is built

    try:
        r, g, b = ImageColor.getrgb(name.strip().lower().replace(" ", ""))[:3]
    except (ValueError, AttributeError):
        return FALLBACK
    return (r / 255.0, g / 255.0, b / 255.0, 1.0)


def rgba(name: str) -> list[float]:
    return list(rgba_tuple(name))


def known(name: str) -> bool:
    return rgba_tuple(name) != FALLBACK or name.strip().lower() in ("grey", "gray")
