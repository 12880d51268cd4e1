"""The `csfd` command line. Bad input gives one clear line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from csfd import __version__
from csfd.commands import COMMANDS
from csfd.config import DEFAULT_CONFIG_DIR
from csfd.errors import CsfdError

EXIT_OK = 0
EXIT_FAILURE = 1  # a runtime failure (systemd restarts on it with Restart=on-failure)
EXIT_USAGE = 2  # bad options, bad config (systemd: do not expect a restart to help)

Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # One line, no usage dump: the user sees what is wrong at once.
        self.exit(EXIT_USAGE, f"csfd: error: {message} (see `{self.prog} --help`)\n")


def add_config_dir(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config-dir",
        type=Path,
        default=DEFAULT_CONFIG_DIR,
        help="directory with defaults.toml, team.toml and robots/ (default: %(default)s)",
    )


def cancel_on_sigterm() -> None:
    """From now on SIGTERM cancels the running task (a command's main), as Ctrl-C does, so
    its cleanup runs."""
    main = asyncio.current_task()
    assert main is not None
    with contextlib.suppress(NotImplementedError):  # no loop signal handlers outside Unix
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, main.cancel)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="csfd", description="CS Freiburg robot daemon and tools")
    parser.add_argument("--version", action="version", version=f"csfd {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"csfd.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except CsfdError as e:
        print(f"csfd: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
