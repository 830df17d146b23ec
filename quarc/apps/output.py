"""Where a command writes its output: a file (its folder made when missing; written whole or not
at all, :func:`quarc.files.open_atomic`), or ``-`` for stdout."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from quarc.files import open_atomic


@contextmanager
def open_output(path: str) -> Iterator[TextIO]:
    if path == "-":
        yield sys.stdout
        sys.stdout.flush()
    else:
        with open_atomic(Path(path)) as f:
            yield f
