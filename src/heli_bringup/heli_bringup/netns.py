"""Two hosts on one machine: two network namespaces joined by a veth pair (root only; Linux ``ip``).

What a split graph (``heli run ... --only``) needs from a lab network, made here so tests and
``heli bench`` run the two halves of a graph with real networking between them: each namespace has
its own loopback and one end of the pair with its own address, and a route for the discovery
multicast (``224.0.0.0/4``) on it, so DDS's SUBNET discovery and its traffic stay on that veth.
:meth:`VethPair.link` takes the link down and up (``tc netem`` is not available here; ``ip link set
DEV down`` is).  Every exit path deletes both namespaces (and with them the pair); names carry the
creating process's PID, so two runs never share them and a run removes only its own.
"""

from __future__ import annotations

import os
import shutil
import subprocess

__all__ = ["VethPair", "unavailable"]


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise OSError(f"ip {' '.join(args)}: {r.stderr.strip() or r.returncode}")


def unavailable() -> str:
    """Why namespaces cannot be made here ("" if they can)."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root (CAP_SYS_ADMIN, CAP_NET_ADMIN)"
    probe = f"helip{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except OSError as e:
        return f"cannot make a network namespace: {e}"
    try:
        _ip("netns", "del", probe)
    except OSError:
        pass
    return ""


class VethPair:
    """Namespaces ``a`` and ``b`` (hosts 10.231.N.1 and .2) joined by a veth pair; use as a context manager."""

    SUBNET = "10.231"

    def __init__(self, tag: str = ""):
        tag = tag or str(os.getpid() % 100000)
        self.ns = {"a": f"heli{tag}a", "b": f"heli{tag}b"}
        self.dev = {"a": f"hv{tag}a", "b": f"hv{tag}b"}  # at most 15 characters
        net = int(tag) % 250 if tag.isdigit() else 0
        self.addr = {"a": f"{self.SUBNET}.{net}.1", "b": f"{self.SUBNET}.{net}.2"}
        self._made: list[str] = []

    def __enter__(self) -> "VethPair":
        try:
            for side in "ab":
                _ip("netns", "add", self.ns[side])
                self._made.append(self.ns[side])
            _ip("link", "add", self.dev["a"], "netns", self.ns["a"], "type", "veth",
                "peer", "name", self.dev["b"], "netns", self.ns["b"])
            for side in "ab":
                n = self.ns[side]
                _ip("-n", n, "link", "set", "lo", "up")
                _ip("-n", n, "addr", "add", f"{self.addr[side]}/24", "dev", self.dev[side])
                self.link(True, side)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def link(self, up: bool, side: str = "b") -> None:
        """Take ``side``'s end of the pair down or up (up again: the multicast route, which going down
        removed, is put back)."""
        n, dev = self.ns[side], self.dev[side]
        _ip("-n", n, "link", "set", dev, "up" if up else "down")
        if up:
            _ip("-n", n, "route", "replace", "224.0.0.0/4", "dev", dev)

    def prefix(self, side: str) -> list[str]:
        """The argv prefix that runs a command on ``side``'s host."""
        return ["ip", "netns", "exec", self.ns[side]]

    def close(self) -> None:
        """Delete the namespaces this object made (the veth pair goes with them)."""
        while self._made:
            name = self._made.pop()
            try:
                _ip("netns", "del", name)
            except OSError:
                pass
