"""The layered configuration: the shipped etc/ loads, and each kind of mistake is named."""

from __future__ import annotations

import copy
import math
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from csfd.config import Config, build, load_config, load_layers, load_team
from csfd.errors import ConfigError
from teamnet.pki import TeamCA
from tests.conftest import ETC, copy_etc, run_csfd


def test_shipped_team_has_goalkeeper_and_three_field_players() -> None:
    team = load_team(ETC)
    assert len(team) == 4
    roles = sorted(c.robot.roles for c in team.values())
    assert roles.count(("goalkeeper",)) == 1
    assert roles.count(("active", "strategic", "support")) == 3
    numbers = {c.robot.number for c in team.values()}
    assert len(numbers) == 4


def test_layers_override_in_order(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    with (etc / "team.toml").open("a") as f:
        f.write("\n[loop]\nperiod_s = 0.05\n")
    with (etc / "robots" / "alpha.toml").open("a") as f:
        f.write("\n[loop]\nperiod_s = 0.02\n")
    assert load_config(etc, "alpha").loop.period_s == 0.02
    assert load_config(etc, "bravo").loop.period_s == 0.05
    # A layer only replaces what it names.
    assert load_config(etc, "alpha").loop.watchdog_every_cycles == 1


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        ("[loop]\nperiod_z = 0.1\n", "loop.period_z", "no such key (did you mean 'period_s'?"),
        ('[loop]\nperiod_s = "fast"\n', "loop.period_s", "a number"),
        ("[loop]\nperiod_s = 7.0\n", "loop.period_s", "a value in [0.005, 1.0]"),
        ('[log]\nformat = "xml"\n', "log.format", "one of 'human', 'json'"),
        ("number = 2.5\n", "robot.number", "an integer"),
        ('roles = ["libero"]\n', "robot.roles[0]", "one of"),
        ("[field]\ngoal_width_m = 5.0\n", "field", "goal_width_m must be smaller"),
    ],
)
def test_bad_values_name_file_key_and_expectation(
    tmp_path: Path, text: str, key: str, expected: str
) -> None:
    etc = copy_etc(tmp_path)
    robot_file = etc / "robots" / "alpha.toml"
    lines = robot_file.read_text().splitlines(keepends=True)
    if text.startswith("["):
        lines.append("\n" + text)
    else:  # a key of the [robot] table: replace the line that sets it
        name = text.split(" = ")[0]
        lines = [text if line.startswith(name + " = ") else line for line in lines]
    robot_file.write_text("".join(lines))
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert info.value.key == key
    assert expected in info.value.expected
    # Keys set by the robot layer are blamed on the robot file.
    if key != "field":
        assert info.value.file == str(robot_file)


def test_missing_key_in_defaults_is_named(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    defaults = etc / "defaults.toml"
    # Drop the [loop] table's period_s line (the first line that sets exactly that key).
    text = re.sub(r"^period_s = .*$", "", defaults.read_text(), count=1, flags=re.M)
    defaults.write_text(text)
    with pytest.raises(ConfigError, match=r"loop\.period_s.*missing"):
        load_config(etc, "alpha")


def test_unknown_robot_and_broken_toml(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    with pytest.raises(ConfigError, match="there is no robot 'zeta'"):
        load_config(etc, "zeta")
    (etc / "robots" / "alpha.toml").write_text("[robot\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(etc, "alpha")
    with pytest.raises(ConfigError, match="nowhere is not a directory"):
        load_config(tmp_path / "nowhere", "alpha")


def test_robot_name_must_match_its_file(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    f = etc / "robots" / "alpha.toml"
    f.write_text(f.read_text().replace('name = "alpha"', 'name = "bravo"'))
    with pytest.raises(ConfigError, match="robot.name"):
        load_config(etc, "alpha")


# ---------------------------------------------------------------------------------------------
# Values that used to pass (issue 17 item 6) and messages in the user's words (issue 18 item 2)


def _set_in_robot_file(etc: Path, robot: str, table: str, line: str) -> Path:
    """Set `line` (key = value) in `table` of the robot's file, replacing the key if the
    table already sets it there."""
    path = etc / "robots" / f"{robot}.toml"
    text = path.read_text()
    key = line.split(" = ")[0]
    header = f"[{table}]\n"
    if header in text:
        head, _, body = text.partition(header)
        body = re.sub(rf"^{re.escape(key)} = .*\n", "", body, count=1, flags=re.M)
        text = f"{head}{header}{line}\n{body}"
    else:
        text += f"\n{header}{line}\n"
    path.write_text(text)
    return path


def _float_leaves(data: Any, prefix: str = "") -> list[tuple[str, list[Any], Any]]:
    """(dotted key, path of keys and indices, value) of every float in a TOML tree."""
    leaves: list[tuple[str, list[Any], Any]] = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        dotted = f"{prefix}[{k}]" if isinstance(k, int) else f"{prefix}.{k}".lstrip(".")
        if isinstance(v, float):
            leaves.append((dotted, [k], v))
        elif isinstance(v, dict | list):
            leaves.extend((d, [k, *path], x) for d, path, x in _float_leaves(v, dotted))
    return leaves


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_no_float_of_the_config_may_be_nan_or_infinite(bad: float) -> None:
    """Every float the shipped configuration sets, one at a time: nan compares false with
    every bound, so only a finiteness check stops it."""
    merged, origin = load_layers(ETC, "alpha")
    leaves = _float_leaves(merged)
    assert len(leaves) > 100  # the walk sees the whole tree
    for dotted, path, _value in leaves:
        data = copy.deepcopy(merged)
        holder: Any = data
        for k in path[:-1]:
            holder = holder[k]
        holder[path[-1]] = bad
        with pytest.raises(ConfigError) as info:
            build(Config, data, origin, "alpha.toml")
        assert info.value.key == dotted
        assert info.value.expected == f"a finite number, got {bad!r}"


@pytest.mark.parametrize(
    ("table", "line", "key"),
    [
        ("loop", "period_s = nan", "loop.period_s"),
        ("loop", "overrun_fraction = nan", "loop.overrun_fraction"),
        ("teamnet", "lease_s = nan", "teamnet.lease_s"),
        ("teamnet", "stale_after_s = inf", "teamnet.stale_after_s"),
        ("pioneer", "max_v_m_s = nan", "pioneer.max_v_m_s"),
        ("robot", "sim_start = { x_m = nan, y_m = 0.0, theta_rad = 0.0 }", "robot.sim_start.x_m"),
    ],
)
def test_nan_and_inf_in_a_file_are_named(tmp_path: Path, table: str, line: str, key: str) -> None:
    etc = copy_etc(tmp_path)
    path = _set_in_robot_file(etc, "alpha", table, line)
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(path), key)
    assert "a finite number" in info.value.expected


@pytest.mark.parametrize(
    ("endpoint", "problem"),
    [
        ("tcp/127.0.0.1:99999", "port '99999' is not a number in [0, 65535]"),
        ("tcp/not-an-endpoint", "expected tcp/<host>:<port>"),
        ("bogus/1.2.3.4:1", "unknown protocol 'bogus'"),
        ("", "'' is not an endpoint"),
        ("tcp/300.1.2.3:7447", "'300.1.2.3' is not an IPv4 address"),
        ("tcp/[::g]:7447", "'::g' is not an IPv6 address"),
        ("tcp/bad_host:7447", "'bad_host' is not a host name or address"),
        ("tcp/127.0.0.1:", "port '' is not a number"),
    ],
)
def test_invalid_zenoh_endpoints_fail_at_load(tmp_path: Path, endpoint: str, problem: str) -> None:
    etc = copy_etc(tmp_path)
    path = _set_in_robot_file(
        etc, "alpha", "teamnet", f"connect = [{endpoint!r}]".replace("'", '"')
    )
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(path), "teamnet.connect[0]")
    assert problem in info.value.expected


@pytest.mark.parametrize(
    "endpoint",
    ["tls/localhost:7447", "tls/[::1]:7447", "tls/0.0.0.0:0", "quic/robot-2.field.lan:7447"],
)
def test_valid_zenoh_endpoints_load(tmp_path: Path, endpoint: str) -> None:
    etc = copy_etc(tmp_path)
    _set_in_robot_file(etc, "alpha", "teamnet", f'listen = ["{endpoint}"]')
    assert load_config(etc, "alpha").teamnet.listen == (endpoint,)


def test_endpoints_must_match_the_security_mode(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    _set_in_robot_file(etc, "alpha", "teamnet", 'listen = ["tcp/127.0.0.1:7447"]')
    path = _set_in_robot_file(etc, "alpha", "teamnet", 'tls = "mtls"')
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(path), "teamnet")
    assert "endpoint 'tcp/127.0.0.1:7447' is not tls/ or quic/" in info.value.expected


def test_duplicate_robot_numbers_are_refused(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    alpha = load_config(etc, "alpha").robot.number
    path = _set_in_robot_file(etc, "bravo", "robot", f"number = {alpha}")
    with pytest.raises(ConfigError) as info:
        load_config(etc, "bravo")
    assert (info.value.file, info.value.key) == (str(path), "robot.number")
    assert f"'alpha' is number {alpha} too" in info.value.expected
    with pytest.raises(ConfigError, match="no teammate has"):
        load_team(etc)


def test_a_socket_dir_too_long_for_a_unix_socket_is_refused(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    long_dir = tmp_path / ("d" * 100)
    _set_in_robot_file(etc, "alpha", "status", f'socket_dir = "{long_dir}"')
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert info.value.key == "status.socket_dir"
    assert "a Unix socket path holds at most 107" in info.value.expected


@pytest.mark.parametrize("where", ["under-a-file", "proc"])
def test_a_socket_dir_the_daemon_cannot_write_is_refused(tmp_path: Path, where: str) -> None:
    """Tried for real (the suite may run as root, whom permission bits do not stop)."""
    etc = copy_etc(tmp_path)
    (tmp_path / "a-file").write_text("")
    target = tmp_path / "a-file" / "sockets" if where == "under-a-file" else Path("/proc/csfd")
    _set_in_robot_file(etc, "alpha", "status", f'socket_dir = "{target}"')
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert info.value.key == "status.socket_dir"
    assert f"a directory the daemon can write in: {target}" in info.value.expected


def test_messages_say_what_is_wrong_in_the_users_words(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    with pytest.raises(ConfigError) as info:
        load_config(etc, "zeta")
    assert str(info.value) == (
        f"{etc / 'team.toml'}: there is no robot 'zeta' in the team "
        "(team.members: goalie, alpha, bravo, charlie)"
    )
    (etc / "robots" / "charlie.toml").unlink()
    with pytest.raises(ConfigError) as info:
        load_config(etc, "charlie")
    assert str(info.value) == (
        f"{etc / 'robots' / 'charlie.toml'}: no such file "
        "(robot 'charlie' is in team.members, so it needs this file)"
    )
    (etc / "team.toml").unlink()
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert str(info.value) == f"{etc / 'team.toml'}: no such file (it lists the team's members)"
    assert ": -:" not in str(info.value)


def test_a_bad_value_stops_csfd_run_at_once_with_one_line(tmp_path: Path) -> None:
    """`loop.period_s = nan` used to spin the daemon at 100 % CPU, deaf to signals."""
    etc = copy_etc(tmp_path)
    path = _set_in_robot_file(etc, "alpha", "loop", "period_s = nan")
    result = run_csfd("run", "--sim", "--robot", "alpha", "--config-dir", str(etc))
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"csfd: error: {path}: loop.period_s: a finite number, got nan"
    ]
    assert result.stdout == ""


def test_the_daemons_certificates_must_exist(tmp_path: Path) -> None:
    """Checked at load for the commands that run a daemon (it used to fail with exit 1
    after its devices had started)."""
    etc = copy_etc(tmp_path)
    pki = etc / "zenoh" / "pki"
    shutil.rmtree(pki, ignore_errors=True)
    load_config(etc, "alpha")  # tools that never open the team link do not need them
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha", check_files=True)
    assert (info.value.file, info.value.key) == (str(etc / "defaults.toml"), "teamnet.tls_root_ca")
    assert info.value.expected.startswith(f"no such file: {pki / 'ca.pem'} (make the team's")
    assert f"csfd team certs --config-dir {etc} --out {pki}" in info.value.expected
    ca = TeamCA.create(pki)
    ca.issue("bravo")
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha", check_files=True)
    assert info.value.key == "teamnet.tls_certificate"
    assert f"no such file: {pki / 'alpha.crt'}" in info.value.expected
    assert load_config(etc, "bravo", check_files=True).teamnet.tls == "mtls"


def test_the_credentials_file_must_exist_with_usrpwd(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    path = _set_in_robot_file(etc, "alpha", "teamnet", 'credentials_file = "zenoh/nothing.txt"')
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha", check_files=True)
    assert (info.value.file, info.value.key) == (str(path), "teamnet.credentials_file")
    assert f"no such file: {etc / 'zenoh' / 'nothing.txt'}" in info.value.expected
    creds = etc / "zenoh" / "test-credentials.txt"
    creds.write_text("".join(f"{u}:pw\n" for u in ("goalie", "bravo", "charlie", "watch")))
    path = _set_in_robot_file(
        etc, "alpha", "teamnet", 'credentials_file = "zenoh/test-credentials.txt"'
    )
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha", check_files=True)
    assert (info.value.file, info.value.key) == (str(path), "teamnet.credentials_file")
    assert info.value.expected == f"{creds} has no line for user 'alpha'"
    creds.write_text("alpha-without-a-password\n")
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha", check_files=True)
    assert info.value.expected == f"{creds}:1: expected `user:password`"


def test_a_table_wide_error_names_the_file_that_set_the_key(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    defaults = etc / "defaults.toml"
    text = re.sub(
        r"^socket_dir = .*$", 'socket_dir = "/proc/csfd"', defaults.read_text(), flags=re.M
    )
    defaults.write_text(text)
    (etc / "team.toml").write_text(
        "\n".join(
            line
            for line in (etc / "team.toml").read_text().splitlines()
            if not line.startswith(("[status]", "socket_dir"))
        )  # fmt: skip
        + "\n"
    )
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(defaults), "status.socket_dir")


def test_csfd_run_without_certificates_says_how_to_make_them(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    shutil.rmtree(etc / "zenoh" / "pki", ignore_errors=True)
    result = run_csfd("run", "--sim", "--robot", "alpha", "--config-dir", str(etc))
    assert result.returncode == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"csfd: error: {etc / 'defaults.toml'}: teamnet.tls_root_ca: no such")
    assert "csfd team certs" in line


@pytest.mark.parametrize(
    ("table", "line", "key", "expected"),
    [
        (
            "teamnet",
            'readers = ["watch", "Watch!"]',
            "teamnet.readers[1]",
            "'Watch!' is not a name",
        ),
        ("teamnet", 'user = "a/b"', "teamnet.user", "'a/b' is not a name"),
        ("robot", 'name = "alpha/**"', "robot.name", "'alpha/**' is not a name"),
    ],
)
def test_names_that_cannot_be_keys_or_certificates_are_refused(
    tmp_path: Path, table: str, line: str, key: str, expected: str
) -> None:
    """They used to fail at run time, when the team link opened (InvalidName)."""
    etc = copy_etc(tmp_path)
    path = _set_in_robot_file(etc, "alpha", table, line)
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(path), key)
    assert expected in info.value.expected


def test_team_names_and_members_are_checked(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    team = etc / "team.toml"
    original = team.read_text()
    team.write_text(original.replace('name = "csf"', 'name = "CS Freiburg"'))
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(team), "team.name")
    assert "'CS Freiburg' is not a name" in info.value.expected
    team.write_text(original.replace('"charlie"]', '"charlie", "alpha"]'))
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(team), "team")
    assert info.value.expected == "team.members names 'alpha' more than once"


def test_a_reader_cannot_also_be_a_member(tmp_path: Path) -> None:
    """Readers write nothing: a member among them would be silenced."""
    etc = copy_etc(tmp_path)
    path = _set_in_robot_file(etc, "alpha", "teamnet", 'readers = ["watch", "bravo"]')
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert (info.value.file, info.value.key) == (str(path), "teamnet.readers")
    assert info.value.expected == "names that are not team members: 'bravo' would write nothing"
