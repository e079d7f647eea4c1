"""The ``wormenv`` command line: one subcommand family per subpackage.

Each subpackage that offers commands has a ``cli`` module with ``register(subparsers)``, which
adds its subcommands and sets ``func`` on each parser. ``wormenv demo`` is the main job that
``make demo`` runs.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Subpackages whose cli modules add commands, in the order they appear in --help.
COMMAND_MODULES = ("wormenv.topology.cli", "wormenv.topology.knots",
                   "wormenv.meanfield.cli", "wormenv.sim.cli",
                   "wormenv.envs.cli", "wormenv.demo", "wormenv.sweep.cli",
                   "wormenv.viewer.cli", "wormenv.bench_cli")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wormenv",
        description="Simulate, measure and control tangling in active filaments.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:   # that subpackage offers no commands (yet)
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:   # bad input: say what was wrong, no traceback
        print(f"wormenv {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
