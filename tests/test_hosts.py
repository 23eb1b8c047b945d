"""A server's address is checked before the server starts: one error line, no internal error (issue 43)."""

from __future__ import annotations

import os
import time

import pytest

from cdpr_drake import cli
from cdpr_drake.common.errors import HostError
from cdpr_drake.common.hosts import listen_host

SWEEP = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "sweep_tracking.yaml")
BAD_HOSTS = [
    ("evil host", "not a host name"),
    ("8.8.8.8", "not an address of this machine"),
    ("localhost:80", "without a port"),
    ("[::1]:80", "without a port"),
    ("256.1.1.1", "not an IPv4 address"),
    ("no-such-host.invalid", "no such host|did not resolve"),
    ("", "an empty address"),
    ("a" * 300, "not a host name"),
]


@pytest.mark.parametrize(("host", "message"), BAD_HOSTS, ids=[h[:20] or "empty" for h, _ in BAD_HOSTS])
def test_a_bad_host_is_one_error_naming_the_option_within_the_lookup_timeout(host, message):
    t0 = time.perf_counter()
    with pytest.raises(HostError, match=message):
        listen_host(host)
    assert time.perf_counter() - t0 < 4.0


@pytest.mark.parametrize("host", ["localhost", "127.0.0.1", "127.0.0.2", "0.0.0.0"])
def test_an_address_of_this_machine_is_taken(host):
    assert listen_host(host) == host


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "--host", "evil host"],
        ["simulate", "--host", "8.8.8.8"],
        ["simulate", "--host", "localhost:80"],
        ["teleop", "--host", "8.8.8.8", "--duration", "1"],
        ["sweep", SWEEP, "--host", "no such host"],
    ],
    ids=["simulate-space", "simulate-foreign", "simulate-port", "teleop", "sweep"],
)
def test_every_command_with_a_host_refuses_a_bad_one_before_it_starts_a_server(tmp_path, capsys, command):
    out = ["--out", str(tmp_path / "out")] if command[0] != "teleop" else []
    t0 = time.perf_counter()
    assert cli.main([*command, *out]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --host ") and err.count("\n") == 1, err
    assert time.perf_counter() - t0 < 5.0
