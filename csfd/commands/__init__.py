"""The `csfd` subcommands. Each module here has `register(subparsers)`, which adds its parser
and sets `handler` (a function of the parsed arguments returning the exit code)."""

# Module names under csfd.commands, in the order `csfd --help` lists them.
COMMANDS: tuple[str, ...] = (
    "run",
    "status",
    "bench",
    "roles",
    "plan",
    "vision",
    "calibrate",
    "device",
    "sim_device",
    "router",
    "team",
)
