"""The ``quarc`` command: thin argument parsing over library functions.

The commands come from command modules found through :data:`COMMANDS` (entry-point group
``quarc.commands`` for plugins): each has ``add_parsers(sub, bench_sub)``, which adds its
subcommands (and ``quarc bench`` subcommands) with ``set_defaults(func=...)``. A command module
imports nothing heavy at module level, so that ``quarc --help`` stays fast; a registered module
that cannot be imported is an error.
"""

from __future__ import annotations

import argparse
import re
import sys

from quarc import __version__
from quarc.errors import Interrupted, QuarcError
from quarc.registry import Registry
from quarc.secrets import scrub_known
from quarc.strict import did_you_mean

COMMANDS = Registry("command module", group="quarc.commands")
for _name in ("tasks", "sim", "models", "eval"):
    COMMANDS.register(_name, f"quarc.apps.{_name}_commands:add_parsers")
COMMANDS.register("web", "quarc.apps.web.commands:add_parsers")
COMMANDS.register("robustness", "quarc.apps.robustness_commands:add_parsers")


_INVALID_CHOICE = re.compile(r"invalid choice: '(?P<word>[^']*)' \(choose from (?P<choices>.*?)\)$")


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error on one line (and where to look for the usage)."""

    def error(self, message):
        m = _INVALID_CHOICE.search(message)  # argparse names the choices; say which one was meant
        if m:
            message += did_you_mean(m["word"], re.findall(r"'([^']*)'", m["choices"]) or m["choices"].split(", "))
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="quarc", description="The QuARC benchmark: tasks, world model, judge, planners.")
    p.add_argument("--version", action="version", version=f"quarc {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    bench = sub.add_parser("bench", help="measure speed (writes JSON)")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True)
    for name in COMMANDS.names():
        COMMANDS.load(name)(sub, bench_sub)
    return p


def main(argv=None) -> int:
    """Run a command; every error the user can act on is one line on stderr and a non-zero exit
    (2: the input cannot be used; 130: interrupted)."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except Interrupted as e:
        print(f"quarc: {scrub_known(str(e))}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("quarc: interrupted", file=sys.stderr)
        return 130
    except QuarcError as e:
        print(f"quarc: error: {scrub_known(str(e))}", file=sys.stderr)  # a secret the message picked up: ***
        return 2
    except BrokenPipeError:
        return 0
    except OSError as e:  # a path that cannot be written or read: say which, not a traceback
        where = f": {e.filename}" if e.filename else ""
        print(f"quarc: error: {scrub_known(str(e.strerror or e))}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
