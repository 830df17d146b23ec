"""Which files of a run folder the app may serve: nothing outside it, nothing hidden, no secrets."""

from __future__ import annotations

from pathlib import Path, PurePosixPath

#: What a run folder holds that a page shows, by suffix, with its media type. Anything else
#: (HTML, scripts, SVG, databases) is not served; ``config.json`` is served only redacted.
MEDIA_TYPES = {
    ".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif",
    ".mp4": "video/mp4", ".webm": "video/webm",
    ".txt": "text/plain; charset=utf-8", ".md": "text/plain; charset=utf-8",
    ".json": "application/json", ".jsonl": "text/plain; charset=utf-8",
}


def inside(root: str | Path, rel: str) -> Path | None:
    """The regular file ``rel`` names inside ``root``, or None when it is not one.

    ``rel`` is the already URL-decoded path below ``root``. Refused: an empty or absolute path,
    ``..`` or hidden (``.name``) parts, backslashes and NUL, and any path whose real location
    (symbolic links followed) is outside ``root``.
    """
    if not rel or "\x00" in rel or "\\" in rel:
        return None
    p = PurePosixPath(rel)
    if p.is_absolute() or not p.parts or any(part == ".." or part.startswith(".") for part in p.parts):
        return None
    try:
        base = Path(root).resolve(strict=True)
        real = (base / p).resolve(strict=True)
    except (OSError, RuntimeError, ValueError):
        return None
    if not real.is_relative_to(base) or not real.is_file():
        return None
    return real


def media_type(path: Path) -> str | None:
    """The type a servable file is sent with, or None when its kind is not served."""
    return MEDIA_TYPES.get(path.suffix.lower())
