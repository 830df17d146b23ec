"""Task files that the project reads but does not redistribute: where they are kept once fetched,
and how they are recognised.

The original QuARC v1 files (the seed paper's public repository, folder ``src/config/final_task``)
are GPL-3.0; this project ships none of their text. ``quarc tasks fetch quarc-v1`` downloads them
at the pinned commit (or copies them from a clone the user has) into :func:`folder`, and the task
source ``quarc-v1`` reads them from there. Only their names and SHA-256 digests are recorded here:
a file is accepted when its bytes hash to the recorded digest, and refused otherwise.

The folder is ``$QUARC_DATA_DIR/quarc-v1`` when ``QUARC_DATA_DIR`` is set, else
``~/.cache/quarc/quarc-v1`` (beside the embedded model's ``~/.cache/quarc/models``).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from quarc.errors import TaskSourceError

DATA_DIR_ENV = "QUARC_DATA_DIR"


@dataclass(frozen=True)
class Release:
    """A set of task files published elsewhere, pinned to one commit of its repository."""

    name: str  # the task source's name (``--tasks NAME``)
    repo: str  # GitHub owner/name
    commit: str  # the full 40-hex commit the digests are of
    folder: str  # the files' folder in the repository
    license: str
    files: dict[str, str]  # file name -> SHA-256 (hex) of its bytes at ``commit``

    @property
    def raw_base(self) -> str:
        """GitHub's raw-file URL of :attr:`folder` at :attr:`commit` (a file is ``raw_base/NAME``)."""
        return f"https://raw.githubusercontent.com/{self.repo}/{self.commit}/{self.folder}"

    @property
    def fetch_command(self) -> str:
        return f"quarc tasks fetch {self.name}"


#: The five category files of QuARC v1 (150 tasks), digests computed from the reference copy of
#: commit a952f48 and checked against the repository at that commit (same bytes).
QUARC_V1 = Release(
    name="quarc-v1",
    repo="HCIS-Lab/Affordance-Guided-Self-Consistent-MLLM",
    commit="a952f4838d98640f7a0e62e23617f2511eaa8cac",
    folder="src/config/final_task",
    license="GPL-3.0",
    files={
        "amount_ambiguity.yaml": "27c1d0b61a05115f9dda5819d82899e46470426b5a9a9993e24763f3922edf16",
        "distance.yaml": "58fffce2d5682d321172c1541ec0f9c7f16dae176da3fc75467b2b514256f1fa",
        "general_easy.yaml": "bf412a88ac8b770d8e4d50c07c5343b8242dd101383b74edeb16489dff3033e7",
        "obstacles.yaml": "171ac1ec986a13c0a559e3cfd3da44fe36d63c07faf3712d1fbb973171789725",
        "spatial_relationship.yaml": "a46026b7f22529d9d425a8e719b7814325d76604c06e9918d20e1b5c6fd2e640",
    },
)

RELEASES = {QUARC_V1.name: QUARC_V1}
#: Each task file is ~30 KB; a download larger than this is refused before it is hashed.
MAX_FILE_BYTES = 1_000_000


def data_dir() -> Path:
    """Where fetched task files are kept: ``$QUARC_DATA_DIR``, else ``~/.cache/quarc``."""
    env = os.environ.get(DATA_DIR_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "quarc"


def folder(release: Release = QUARC_V1) -> Path:
    return data_dir() / release.name


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def problem(release: Release, name: str, data: bytes) -> str | None:
    """Why ``data`` is not the file ``name`` of ``release`` (``None`` when it is)."""
    want = release.files.get(name)
    if want is None:
        return f"{name} is not a file of {release.name}"
    if len(data) > MAX_FILE_BYTES:
        return f"{name} is {len(data)} bytes, more than any file of {release.name} ({MAX_FILE_BYTES})"
    got = sha256(data)
    if got != want:
        return (f"{name} is not the file of {release.repo} at {release.commit[:7]} "
                f"(SHA-256 {got[:12]}..., expected {want[:12]}...)")
    return None


def verified_folder(release: Release = QUARC_V1) -> Path:
    """The folder holding every file of ``release``, each checked against its digest; else
    :class:`TaskSourceError` with one line that names the command that fetches them."""
    where = folder(release)
    missing, bad = [], []
    for name in release.files:
        try:
            data = (where / name).read_bytes()
        except FileNotFoundError:
            missing.append(name)
            continue
        except OSError as e:
            raise TaskSourceError(f"cannot read {where / name}: {e.strerror or e}") from None
        why = problem(release, name, data)
        if why:
            bad.append(why)
    if missing:
        what = "none of its files" if len(missing) == len(release.files) else f"not {', '.join(missing)}"
        raise TaskSourceError(f"{release.name} is not fetched ({where} holds {what}): run "
                              f"'{release.fetch_command}' (or '{release.fetch_command} --from CLONE')")
    if bad:
        raise TaskSourceError(f"{where}: {bad[0]}; run '{release.fetch_command}' again")
    return where


def identify(path: str | Path) -> Release | None:
    """The release whose files ``path`` holds (a folder whose task files all are files of one
    release, or one such file), by their digests; ``None`` otherwise."""
    p = Path(path)
    try:
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in (".yaml", ".yml", ".json"))
        elif p.is_file():
            files = [p]
        else:
            return None
        if any(f.stat().st_size > MAX_FILE_BYTES for f in files):
            return None
        digests = {sha256(f.read_bytes()) for f in files}
    except OSError:
        return None
    for release in RELEASES.values():
        if digests and digests <= set(release.files.values()):
            return release
    return None
