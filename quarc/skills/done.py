"""``DONE``: the planner says the instruction is complete; the arm does nothing."""

from __future__ import annotations


def run(w, aff, skill):
    return "done", False
