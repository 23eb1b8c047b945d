"""The address a server of the project listens on, checked before the server starts.

A host is a name or an IP address of this machine: ``localhost`` (the default), ``127.0.0.2``,
``0.0.0.0`` (every interface), ``::1``. It is checked by its spelling first (a port, a space or an IPv4
address with a part over 255 is refused without a lookup, which for ``256.1.1.1`` could hang on the
resolver), then resolved within :data:`RESOLVE_SECONDS`, then bound once on a free port, so an address of
another machine (``8.8.8.8``) is one error before Meshcat or Dask would fail on it.
"""

from __future__ import annotations

import ipaddress
import re
import socket
import threading

from cdpr_drake.common.errors import HostError

RESOLVE_SECONDS = 3.0
"""The longest a host name's lookup may take before it is refused."""

_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


def listen_host(host: object, option: str = "--host") -> str:
    """``host`` if a server can listen on it here; else HostError naming ``option`` and what is wrong."""
    if not isinstance(host, str):
        raise HostError(f"{option}: expected a host name or an IP address, got {type(host).__name__}")
    shown = host if len(host) <= 60 else host[:57] + "..."
    if not host:
        raise HostError(f"{option}: an empty address (default localhost: this machine only)")
    address = _literal_address(host)
    if address is None:
        if host.count(":") == 1 or re.fullmatch(r"\[.*\](:\d+)?", host):
            raise HostError(f"{option} {shown!r}: give the address alone, without a port or brackets")
        if re.fullmatch(r"[0-9.]+", host):
            raise HostError(f"{option} {shown!r}: not an IPv4 address (four numbers of 0 to 255)")
        labels = host.rstrip(".").split(".")
        if len(host) > 253 or not all(_LABEL.fullmatch(label) for label in labels):
            raise HostError(f"{option} {shown!r}: not a host name (letters, digits, '-' and '.', no spaces)")
        address = _resolve(host, shown, option)
    _check_bindable(address, shown, option)
    return host


def _literal_address(host: str) -> str | None:
    try:
        return str(ipaddress.ip_address(host))
    except ValueError:
        return None


def _resolve(host: str, shown: str, option: str) -> str:
    """The first address ``host`` resolves to, looked up in a thread that is given up on after a time."""
    box: dict[str, object] = {}

    def look_up() -> None:
        try:
            box["found"] = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as e:
            box["error"] = e

    thread = threading.Thread(target=look_up, daemon=True, name="resolve-host")
    thread.start()
    thread.join(RESOLVE_SECONDS)
    if thread.is_alive():
        raise HostError(f"{option} {shown!r}: the name did not resolve within {RESOLVE_SECONDS:g} s")
    found = box.get("found")
    if not found:
        raise HostError(f"{option} {shown!r}: no such host (the name does not resolve)")
    return str(found[0][4][0])  # type: ignore[index]


def _check_bindable(address: str, shown: str, option: str) -> None:
    family = socket.AF_INET6 if ":" in address else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((address, 0))
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise HostError(
            f"{option} {shown!r}: not an address of this machine, so no server can listen there ({reason})"
        ) from None
