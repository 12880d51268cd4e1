"""What every `csfd` command and benchmark shares on the command line: the parser (one error
line, exit 2; negative numbers as option values; subcommands loaded only when chosen), the
exit codes, the value types that validate an option before any work starts, and the options
every tool spells the same (--config-dir, --plot).

Standard library only: `csfd --help` and a bad option must not wait for numpy and friends.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

EXIT_OK = 0
EXIT_FAILURE = 1  # a runtime failure (systemd restarts on it with Restart=on-failure)
EXIT_USAGE = 2  # bad options, bad config (systemd: do not expect a restart to help)
EXIT_INTERRUPTED = 130  # Ctrl-C on a tool or benchmark: 128 + SIGINT, as shells report it

Handler = Callable[[argparse.Namespace], int]
Configure = Callable[[argparse.ArgumentParser], None]

# A value such as -2,0 or -.5 or -1e-3: never an option name (no csfd option starts with a
# digit), so after an option that takes a value it is that value.
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)")


@dataclass(frozen=True, slots=True)
class Command:
    """A subcommand: its name, its one-line help, and what adds its arguments to its parser
    (called only when the command is chosen)."""

    name: str
    help: str
    configure: Configure


def lazy(entry: str) -> Configure:
    """The function named by "module:function", imported only when it is called."""
    module_name, _, function = entry.partition(":")

    def configure(parser: argparse.ArgumentParser) -> None:
        target: Configure = getattr(importlib.import_module(module_name), function)
        target(parser)

    return configure


class Parser(argparse.ArgumentParser):
    """One error line instead of a usage dump; `configure` fills the parser in on first use."""

    def __init__(self, *args: Any, configure: Configure | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._configure = configure

    def error(self, message: str) -> NoReturn:
        # One line, no usage dump: the user sees what is wrong at once.
        self.exit(EXIT_USAGE, f"csfd: error: {message} (see `{self.prog} --help`)\n")

    def populate(self) -> None:
        """Add the arguments, if that has not happened yet (lazily configured subcommands)."""
        configure, self._configure = self._configure, None
        if configure is not None:
            configure(self)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        self.populate()
        given = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(self._attach_negative_values(given), namespace)

    def _attach_negative_values(self, args: list[str]) -> list[str]:
        """`--goto -2,0` becomes `--goto=-2,0`: argparse would take -2,0 for an option."""
        out: list[str] = []
        i = 0
        while i < len(args):
            token = args[i]
            # The option names of this parser; private, but argparse has no public view.
            action = self._option_string_actions.get(token)
            if (
                action is not None
                and action.nargs is None  # exactly one value
                and i + 1 < len(args)
                and _NEGATIVE_VALUE.match(args[i + 1])
            ):
                out.append(f"{token}={args[i + 1]}")
                i += 2
                continue
            if token == "--":
                out.extend(args[i:])
                break
            out.append(token)
            i += 1
        return out


class _LazySubParsers(argparse._SubParsersAction):  # type: ignore[type-arg]
    """Subcommands whose parsers are configured only when chosen."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        assert isinstance(values, list)
        chosen = self._name_parser_map.get(values[0])
        if isinstance(chosen, Parser):
            chosen.populate()
        super().__call__(parser, namespace, values, option_string)


def add_commands(
    parser: argparse.ArgumentParser, dest: str, commands: Sequence[Command], metavar: str
) -> None:
    """Subcommands of `parser`, each configured by its `Command.entry` when chosen."""
    sub = parser.add_subparsers(
        dest=dest, required=True, metavar=metavar, action=_LazySubParsers, parser_class=Parser
    )
    for c in commands:
        sub.add_parser(c.name, help=c.help, description=c.help, configure=c.configure)


# -- value types: a bad value is `csfd: error: argument --x: ...`, exit 2 -------------------


def _number(text: str, convert: Callable[[str], float]) -> float:
    try:
        value = convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    value = _number(text, float)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text, float)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text}")
    return value


def probability(text: str) -> float:
    value = _number(text, float)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def positive_int(text: str) -> int:
    value = _integer(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def non_negative_int(text: str) -> int:
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text}")
    return value


def port_number(text: str) -> int:
    value = _integer(text)
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port in [1, 65535], got {text}")
    return value


def numbers(count: int, spelling: str) -> Callable[[str], tuple[float, ...]]:
    """A type for `count` finite comma-separated numbers, e.g. numbers(2, "X,Y")."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) != count:
            raise argparse.ArgumentTypeError(
                f"expected {spelling} ({count} comma-separated numbers), got {text!r}"
            )
        if not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
        return values

    parse.__name__ = spelling  # argparse names the type in some messages
    return parse


def writable_file(text: str) -> Path:
    """A file to be written: its directory must exist and be writable now, before the work."""
    path = Path(text)
    where = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory, not a file")
    if not where.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such directory {str(where)!r}")
    if not os.access(where, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: directory {str(where)!r} is not writable")
    return path


# -- options every tool spells the same -------------------------------------------------------

_INSTALLED = ""  # --config-dir's default, resolved by csfd.paths


def config_dir(text: str) -> Path:
    if text == _INSTALLED:
        from csfd.paths import default_config_dir  # the checkout's, /etc/csfd or the wheel's

        return default_config_dir()
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such directory")
    return path


def add_config_dir(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config-dir",
        type=config_dir,
        default=_INSTALLED,
        metavar="DIR",
        help="directory with defaults.toml, team.toml and robots/ (default: $CSFD_CONFIG_DIR, "
        "the checkout's etc/, /etc/csfd, or the copy installed with csfd)",
    )


def add_plot(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--plot", type=writable_file, metavar="FILE.png", help=what)
