"""The command line: the one place that parses arguments and maps errors to exit codes.

Each subcommand lives in ``tigris_companion/commands/<name>.py`` and exposes
``HELP`` (one line), ``configure(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from tigris_companion.errors import ExitCode, TigrisError

COMMANDS = ("plan", "sitl", "mission", "upload", "status", "scenario", "bench", "campaign", "serve", "demo")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tigris-companion",
        description="Informative search for fixed-wing UAVs: plan, upload, fly, replan.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"tigris_companion.commands.{name.replace('-', '_')}")
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return int(args._run(args))
    except TigrisError as err:
        print(f"tigris-companion {args.command}: error: {err}", file=sys.stderr)
        return int(err.exit_code)
    except KeyboardInterrupt:
        print(f"tigris-companion {args.command}: interrupted", file=sys.stderr)
        return int(ExitCode.INTERRUPTED)


if __name__ == "__main__":
    sys.exit(main())
