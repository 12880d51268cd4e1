"""The `csfd` command line: parse, run the chosen command's handler, map the outcome to an
exit code (0 done, 1 runtime failure, 2 bad input, 130 interrupted by Ctrl-C).

Bad input gives one clear line on stderr. Only the chosen command's module is imported, so
`csfd --help` and a bad option answer at once (docs/cli.md).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from csfd import __version__
from csfd.cliargs import EXIT_INTERRUPTED, EXIT_USAGE, Handler, Parser, add_commands
from csfd.commands import COMMANDS
from csfd.errors import CsfdError


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="csfd", description="CS Freiburg robot daemon and tools")
    parser.add_argument("--version", action="version", version=f"csfd {__version__}")
    add_commands(parser, "command", COMMANDS, metavar="COMMAND")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as e:  # --help, --version, or a usage error already printed
            return e.code if isinstance(e.code, int) else EXIT_USAGE
        handler: Handler = args.handler
        return handler(args)
    except CsfdError as e:
        print(f"csfd: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        # Ctrl-C on a tool or benchmark: its cleanup has run; no traceback for the user.
        # (The daemon and `csfd team run` handle SIGINT themselves and stop cleanly, exit 0.)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
