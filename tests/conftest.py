"""Shared fixtures: the CASPR reference models and random robots."""

from __future__ import annotations

import os

import numpy as np
import pytest

from cdpr_drake import CableRobot
from cdpr_drake.model.presets import caspr_reference_dir

CASPR_DIR = caspr_reference_dir()
SUBPROCESS_TIMEOUT_S = 900
"""A test marked ``subprocess`` fails after this long (pytest-timeout) rather than hang the suite; the
slowest (a Dask scheduler with a worker killed mid-sweep) takes about a minute on a loaded 2-core machine."""


def pytest_collection_modifyitems(config, items):
    """Every ``subprocess`` test gets a timeout (its own ``@pytest.mark.timeout`` wins)."""
    for item in items:
        if item.get_closest_marker("subprocess") and not item.get_closest_marker("timeout"):
            item.add_marker(pytest.mark.timeout(SUBPROCESS_TIMEOUT_S))


@pytest.fixture
def caspr_dir() -> str:
    """The CASPR model folder; tests that need it skip with the reason when it is absent."""
    if not os.path.isdir(CASPR_DIR):
        pytest.skip(f"CASPR reference models not found at {CASPR_DIR} (they live in ../shared, beside the clone)")
    return CASPR_DIR


def random_robot(n: int, rng: np.random.Generator, pulleys: bool = False) -> CableRobot:
    """A random n-cable robot: anchors on a 1 m frame, a 0.1 m platform, home at the centre."""
    U = rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 1.0], (n, 3))
    U[: n // 2, 2] = rng.uniform(0.9, 1.0, n // 2)  # half the cables from above
    U[n // 2 :, 2] = rng.uniform(0.0, 0.1, n - n // 2)
    S = rng.uniform(-0.05, 0.05, (n, 3))
    kwargs = {}
    if pulleys:
        kwargs = dict(pulley_radii=rng.uniform(0.005, 0.02, n), pulley_axes=np.tile([0, 0, 1.0], (n, 1)))
    return CableRobot(U, S, home_pose=[0, 0, 0.5, 0, 0, 0], **kwargs)


def random_poses(robot: CableRobot, rng: np.random.Generator, count: int, dp: float, da: float) -> np.ndarray:
    """Poses within dp (m) and da (rad) of home, uniformly in each coordinate."""
    return robot.home_pose + rng.uniform(-1, 1, (count, 6)) * np.r_[np.full(3, dp), np.full(3, da)]


def listening_sockets(pid: int) -> set[tuple[str, int]]:
    """The (address, port) every TCP socket of process ``pid`` and its descendants listens on (Linux /proc).

    Addresses as dotted IPv4 or compressed IPv6 text ("127.0.0.1", "::1", "0.0.0.0", "::").
    """
    import ipaddress

    by_inode: dict[str, tuple[str, int]] = {}
    for name, width in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        if not os.path.exists(name):
            continue
        with open(name) as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                address, port = fields[1].rsplit(":", 1)
                if fields[3] != "0A":  # LISTEN
                    continue
                raw = bytes.fromhex(address)  # /proc gives each 32-bit word in host (little-endian) order
                raw = b"".join(raw[i : i + 4][::-1] for i in range(0, width, 4))
                by_inode[fields[9]] = (str(ipaddress.ip_address(raw)), int(port, 16))
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent = int(f.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            children.setdefault(parent, []).append(int(entry))
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        todo += children.get(p, [])
        try:
            fds = os.listdir(f"/proc/{p}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{p}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("socket:[") and target[8:-1] in by_inode:
                found.add(by_inode[target[8:-1]])
    return found


def only_loopback(sockets: set[tuple[str, int]]) -> bool:
    """True when every address in ``sockets`` is a loopback one (127.0.0.0/8, ::1)."""
    import ipaddress

    return all(ipaddress.ip_address(address).is_loopback for address, _ in sockets)
