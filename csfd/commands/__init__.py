"""The `csfd` subcommands, one module each (docs/cli.md is the map).

A command module has a `configure(parser)` that adds its arguments and sets `handler` (a
function of the parsed arguments returning the exit code). The module is imported only when
its command is chosen, so a command's imports cost nothing to the others or to `--help`.
"""

from csfd.cliargs import Command, lazy

# In the order `csfd --help` lists them.
COMMANDS: tuple[Command, ...] = (
    Command("run", "run one robot's daemon", lazy("csfd.commands.run:configure")),
    Command("status", "print a running daemon's status", lazy("csfd.commands.status:configure")),
    Command(
        "config",
        "lay out a configuration directory, or show a robot's merged settings",
        lazy("csfd.commands.config:configure"),
    ),
    Command(
        "bench",
        "run a benchmark (medians, ratio against a baseline)",
        lazy("csfd.commands.bench:configure"),
    ),
    Command(
        "roles",
        "role assignment on a scenario, or a simulated match",
        lazy("csfd.commands.roles:configure"),
    ),
    Command(
        "plan",
        "plan a path on a scenario (JSON, or JSON lines)",
        lazy("csfd.commands.plan:configure"),
    ),
    Command(
        "vision",
        "segment one camera frame and map what it shows",
        lazy("csfd.commands.vision:configure"),
    ),
    Command(
        "calibrate",
        "calibrate a camera (Tsai or Delaunay interpolation), or a colour class",
        lazy("csfd.commands.calibrate:configure"),
    ),
    Command(
        "device", "talk to one real or simulated device", lazy("csfd.commands.device:configure")
    ),
    Command(
        "sim-device",
        "run one simulated device (pty or TCP)",
        lazy("csfd.commands.device:configure_sim"),
    ),
    Command(
        "match",
        "a real-time match of the four daemons in one simulated world",
        lazy("csfd.commands.match:configure"),
    ),
    Command(
        "report",
        "table 1, formation and errors from the game logs of matches",
        lazy("csfd.commands.report:configure"),
    ),
    Command("router", "run a zenoh router for the team", lazy("csfd.commands.router:configure")),
    Command(
        "view",
        "serve the team live (or replay a match's logs) to the Foxglove app",
        lazy("csfd.commands.view:configure"),
    ),
    Command(
        "team",
        "run the whole team, or watch it on the network",
        lazy("csfd.commands.team:configure"),
    ),
)
