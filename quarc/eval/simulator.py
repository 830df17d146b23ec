"""A simulator process of a pool of worlds (:class:`quarc.eval.pool._Remote` starts it):
``python -m quarc.eval.simulator FD`` serves one pooled world through the socket ``FD`` it was
given (:func:`quarc.eval.pool.simulate`)."""

from __future__ import annotations

import sys
from multiprocessing.connection import Connection

from quarc.eval.pool import simulate


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print("usage: python -m quarc.eval.simulator FD (a socket a world pool passes; not a command to run by hand)",
              file=sys.stderr)
        return 2
    simulate(Connection(int(args[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
