"""Which addresses a process listens on: its UDP and TCP sockets from ``/proc``, and those bound off loopback.

Used to verify that the single-host graph is reachable from this machine only (the Fast DDS profile restricts
every transport to loopback) and by the reliability benchmark (``sockets_off_loopback``).  Linux only.
"""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

_TABLES = (("udp", "udp", 4), ("udp6", "udp", 6), ("tcp", "tcp", 4), ("tcp6", "tcp", 6))
_TCP_LISTEN = "0A"


@dataclass(frozen=True)
class Socket:
    """One bound socket: protocol, local address, port."""

    proto: str
    address: str
    port: int

    @property
    def loopback(self) -> bool:
        """True when only this host can reach it (127.0.0.0/8 or ::1; a wildcard address is not loopback)."""
        return ipaddress.ip_address(self.address).is_loopback

    def __str__(self) -> str:
        host = f"[{self.address}]" if ":" in self.address else self.address
        return f"{self.proto} {host}:{self.port}"


def _address(hex_addr: str, family: int) -> str:
    raw = bytes.fromhex(hex_addr)
    if family == 4:
        return str(ipaddress.IPv4Address(raw[::-1]))
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))   # four host-order 32-bit words
    addr = ipaddress.IPv6Address(words)
    return str(addr.ipv4_mapped) if addr.ipv4_mapped is not None else str(addr)


def _inodes(pid: int) -> set[str]:
    out = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(target[8:-1])
    return out


def process_sockets(pid: int) -> list[Socket]:
    """The UDP sockets and listening TCP sockets of process ``pid`` (sorted, no duplicates)."""
    inodes = _inodes(pid)
    found = set()
    for table, proto, family in _TABLES:
        path = Path(f"/proc/{pid}/net/{table}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            cols = line.split()
            if len(cols) < 10 or cols[9] not in inodes:
                continue
            if proto == "tcp" and cols[3] != _TCP_LISTEN:
                continue
            addr, port = cols[1].rsplit(":", 1)
            found.add(Socket(proto, _address(addr, family), int(port, 16)))
    return sorted(found, key=lambda s: (s.proto, s.address, s.port))


def off_loopback(pid: int) -> list[Socket]:
    """The sockets of ``pid`` that another host could reach (bound to a wildcard or a non-loopback address)."""
    return [s for s in process_sockets(pid) if not s.loopback]
