"""`csfd config`: lay out a robot's configuration directory, or show the merged settings.

csfd config init DIR                 copy csfd's shipped etc/ to DIR (e.g. /etc/csfd)
csfd config show --robot R [--json]  the merged tree of one robot, and its digest
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csfd.cliargs import add_config_dir
from csfd.errors import CsfdError


def configure(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    init = sub.add_parser("init", help="lay out a configuration directory (never overwrites)")
    init.add_argument("directory", type=Path, metavar="DIR")
    init.set_defaults(handler=handle_init)
    show = sub.add_parser("show", help="print one robot's merged configuration and its digest")
    show.add_argument("--robot", required=True)
    add_config_dir(show)
    show.add_argument("--json", action="store_true", help="the tree as one JSON object")
    show.set_defaults(handler=handle_show)


def handle_init(args: argparse.Namespace) -> int:
    from csfd.paths import ConfigDirNotFound, init_config_dir

    target: Path = args.directory
    try:
        written = init_config_dir(target)
    except (FileExistsError, ConfigDirNotFound) as e:
        raise CsfdError(f"{e}; nothing was written") from None
    except OSError as e:
        raise CsfdError(f"cannot write {target}: {e.strerror or e}") from None
    print(f"wrote {len(written)} files to {target}: edit {target / 'robots'}/<name>.toml")
    print(f"(ports and identity), then: csfd run --robot <name> --config-dir {target}")
    return 0


def handle_show(args: argparse.Namespace) -> int:
    from csfd.config import config_digest, load_config, to_dict

    config = load_config(args.config_dir, args.robot)
    tree = to_dict(config)
    digest = config_digest(config)
    if args.json:
        from csfd.runinfo import run_info

        run = run_info(config_digest=digest).as_dict()
        print(json.dumps({"digest": digest, "config": tree, "run": run}))
    else:
        json.dump(tree, sys.stdout, indent=2)
        print(f"\ndigest {digest} (robot {args.robot}, {args.config_dir})")
    return 0
