"""Check a systemd unit with `systemd-analyze verify`, failing on any warning.

`systemd-analyze verify` exits 0 on unknown keys and bad values (it only prints warnings), and
exits 1 when ExecStart is not executable on this machine. So the unit is copied with
ExecStart pointed at this venv's `csfd`, verified as an instance, and any output fails.
Usage: python -m csfd.tools.verify_unit etc/systemd/csfd@.service
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

# systemd-analyze loads the unit and its dependencies; a stuck call must not stall CI.
VERIFY_TIMEOUT_S = 60.0


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m csfd.tools.verify_unit UNIT_FILE", file=sys.stderr)
        return 2
    unit = Path(argv[0])
    analyze = shutil.which("systemd-analyze")
    if analyze is None:
        print(
            "verify_unit: systemd-analyze is not installed (Debian: apt-get install systemd)",
            file=sys.stderr,
        )
        return 1
    csfd = Path(sys.executable).with_name("csfd")
    text = re.sub(r"^ExecStart=\S+", f"ExecStart={csfd}", unit.read_text(), flags=re.M)
    with tempfile.TemporaryDirectory() as tmp:
        instance = Path(tmp) / unit.name.replace("@.", "@alpha.")
        template = Path(tmp) / unit.name
        template.write_text(text)
        instance.symlink_to(template)
        result = subprocess.run(
            [analyze, "verify", "--man=no", str(instance)],
            capture_output=True,
            text=True,
            timeout=VERIFY_TIMEOUT_S,
            check=False,
        )
    output = (result.stdout + result.stderr).strip()
    if result.returncode != 0 or output:
        print(
            f"verify_unit: {unit}: systemd-analyze verify failed "
            f"(exit {result.returncode}):\n{output}",
            file=sys.stderr,
        )
        return 1
    print(f"verify_unit: {unit}: systemd-analyze verify passed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
