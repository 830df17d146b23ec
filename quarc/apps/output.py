"""Where a command writes its output: a file (its folder made when missing; written whole or not
at all, :func:`quarc.files.open_atomic`), or ``-`` for stdout; and the tables a finished run prints."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from quarc.eval import paper
from quarc.eval.table import markdown, robustness_markdown
from quarc.eval.variant_scores import markdown as variants_markdown
from quarc.files import open_atomic


@contextmanager
def open_output(path: str) -> Iterator[TextIO]:
    if path == "-":
        yield sys.stdout
        sys.stdout.flush()
    else:
        with open_atomic(Path(path)) as f:
            yield f


def print_tables(summary: dict, cfg) -> None:
    """The tables of a finished run on stdout, the same for ``quarc eval`` and ``quarc eval
    --serve``: the main table, robustness, the variants' mean and worst-of-K, the paper's numbers."""
    print(markdown(summary["table"], summary.get("constraints")) + robustness_markdown(summary.get("recovery"),
                                                                                      summary.get("perturbation")))
    if summary.get("variants"):  # --paraphrases / --jitter: mean and worst-of-K
        print(variants_markdown(summary["variants"]["planners"], summary["variants"]["k"]))
    if summary.get("paper"):  # --preset paper, report --compare-paper
        print(paper.markdown(summary["paper"], paper.where(cfg.tasks, cfg.sim, cfg.physics)))
