"""``heli param`` through the running orchestrator, as ros2cli goes through its daemon.

A new process that calls a node's parameter services first has to discover the graph: rclpy's start-up,
the participants' announcements, the endpoints' matching -- 0.6-1.5 s a call on this 2-core machine with a
500 Hz graph running, for a 10 ms service call.  ``heli run`` keeps one service client in the domain for its
whole run (it has discovered the graph by the time a person types) and serves it on a Unix socket,
``$XDG_RUNTIME_DIR/heli-<uid>/relay-d<domain>-<pid>.sock`` (or under the temp dir; the directory 0700, the
socket 0600: this user only).  ``heli param`` asks there when a live orchestrator of its domain has one, and
over DDS as before otherwise (``--direct``: always).  The calls are the same standard services ``ros2
param`` calls, from the orchestrator's process: the node sees the same requests and answers in its own words.

The protocol: one JSON object per line each way, ``{"op": OP, "node": NAME, ...}`` ->
``{"result": ...}`` or ``{"error": TEXT}``; a request that is not one (malformed, too long, an unknown op or
node name) is answered with an error and the relay goes on.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import tempfile
import threading
import time
from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace

from .services import ServiceError, SetResult

__all__ = ["Relay", "RelayClient", "Refusal", "relay_dir", "find_relay", "MAX_LINE"]

#: The longest request or answer line (a dump of the controller's ~60 parameters is ~4 KB).
MAX_LINE = 1 << 20
#: s after its start the relay's view of the graph is complete (announcements every 0.5 s, heli_nodekit/dds.py)
SETTLE_S = 3.0
#: What a ROS node name may be here (no namespace: the graph's nodes are at the root).
_NODE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,254}$")


def relay_dir() -> Path:
    return Path(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()) / f"heli-{os.getuid()}"


def _path(domain: int, pid: int) -> Path:
    return relay_dir() / f"relay-d{domain}-{pid}.sock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Refusal(ValueError):
    """A value the relay's start-time checks refused (heli_bringup.overrides.check_live), in their words."""


def find_relay(domain: int | None) -> Path | None:
    """The socket of a live orchestrator of ``domain`` (None: ROS_DOMAIN_ID's; this user's) that accepts a
    connection, or None."""
    domain = domain if domain is not None else int(os.environ.get("ROS_DOMAIN_ID") or 0)
    for path in sorted(relay_dir().glob(f"relay-d{domain}-*.sock")):
        pid = path.stem.rsplit("-", 1)[-1]
        if not (pid.isdigit() and _alive(int(pid))):
            continue
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(0.5)
            try:
                s.connect(str(path))
            except OSError:
                continue  # a socket left by a killed run whose pid was reused, or a relay already closed
            s.sendall(b"\n")  # an empty request: the relay answers it with an error and goes on
        return path
    return None


def _set_checked(c, r) -> dict:
    """``heli param set`` as the CLI's own check does it (heli_bringup.overrides.check_live), then the node."""
    from .overrides import check_live

    try:
        value = check_live(r["node"], str(r["name"]), str(r["text"]))
    except ValueError as e:
        return {"refused": str(e)}
    if value is None:  # not a node of the graphs: its own services judge the text
        return asdict(c.set_parameter(r["node"], str(r["name"]), str(r["text"])))
    return asdict(c.set_value(r["node"], str(r["name"]), value))


def _describe(c, r) -> dict:
    found = c.describe(r["node"], [str(n) for n in r["names"]])
    return {n: {"description": d.description, "read_only": d.read_only,
                "additional_constraints": d.additional_constraints} for n, d in found.items()}


#: op -> (the request's fields besides op and node, what the service client does)
OPS = {
    "list": ((), lambda c, r: c.list_parameters(r["node"])),
    "get": (("names",), lambda c, r: c.get_parameters(r["node"], [str(n) for n in r["names"]])),
    "describe": (("names",), _describe),
    "set_checked": (("name", "text"), _set_checked),
    "dump": ((), lambda c, r: c.dump(r["node"])),
}


def answer(client, line: bytes, settled_at: float = 0.0) -> dict:
    """The answer to one request line, using ``client`` (heli_bringup.services.ServiceClient); a node not in the
    graph is "not there" once the relay's discovery has settled (monotonic ``settled_at``), until then awaited."""
    try:
        req = json.loads(line)
        fields, op = OPS[req["op"]]
        if not isinstance(req.get("node"), str) or not _NODE.match(req["node"]):
            raise ValueError(f"not a node name: {req.get('node')!r}")
        missing = [f for f in fields if f not in req]
        if missing:
            raise ValueError(f"{req['op']} needs {', '.join(missing)}")
    except (ValueError, KeyError, TypeError) as e:  # json.JSONDecodeError is a ValueError
        return {"error": f"not a relay request ({type(e).__name__}: {e})"}
    running = set(client.node.get_node_names())  # the relay has known the graph since the run began
    while req["node"] not in running and time.monotonic() < settled_at:  # ... or is just starting: discovery
        time.sleep(0.05)
        running = set(client.node.get_node_names())
    if req["node"] not in running:
        import difflib

        close = difflib.get_close_matches(req["node"], sorted(running), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return {"error": f"no node {req['node']!r} in {client.where}{hint}; running: {', '.join(sorted(running))}"}
    try:
        return {"result": op(client, req)}
    except ServiceError as e:
        return {"error": str(e)}
    except (ValueError, TypeError) as e:  # a value rclpy cannot make a parameter of
        return {"error": f"{req['op']} {req['node']}: {e}"}


class Relay:
    """The orchestrator's side: a thread serving ``client`` on this run's socket until :meth:`close`."""

    def __init__(self, client, domain: int):
        self.client = client
        d = relay_dir()
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
        if d.stat().st_uid != os.getuid() or d.stat().st_mode & 0o077:
            raise OSError(f"{d} is not this user's alone: no relay (heli param goes over DDS)")
        self.path = _path(domain, os.getpid())
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()  # a pid reused after a crash
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.bind(str(self.path))
        os.chmod(self.path, 0o600)
        self._sock.listen(4)
        self._sock.settimeout(0.2)
        self._stop = threading.Event()
        self.settled_at = time.monotonic() + SETTLE_S
        self._thread = threading.Thread(target=self._serve, name="heli-param-relay", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return  # closed
            with conn:
                conn.settimeout(2.0)  # a client that connects and says nothing holds the relay no longer
                try:
                    line = _read_line(conn)
                    reply = (answer(self.client, line, self.settled_at) if line is not None
                             else {"error": "request too long"})
                    conn.sendall(json.dumps(reply, default=str).encode() + b"\n")
                except OSError:
                    continue  # the client left

    def close(self) -> None:
        self._stop.set()
        self._sock.close()
        self._thread.join(timeout=self.client.timeout + 3.0)
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()


def _read_line(conn) -> bytes | None:
    """One line from ``conn`` (without the newline), None if longer than MAX_LINE."""
    buf = bytearray()
    while b"\n" not in buf:
        chunk = conn.recv(65536)
        if not chunk:
            break
        buf += chunk
        if len(buf) > MAX_LINE:
            return None
    return bytes(buf.split(b"\n", 1)[0])


class RelayClient:
    """``heli param``'s side: ServiceClient's list / get / describe / dump, and set as the verb checks it, asked of a
    relay."""

    def __init__(self, path: Path, timeout: float):
        self.path, self.timeout = path, timeout

    def __enter__(self) -> "RelayClient":
        return self

    def __exit__(self, *exc) -> None:
        pass

    def _ask(self, op: str, **fields):
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(self.timeout + 2.0)  # the relay's own service timeout, then the way back
            s.connect(str(self.path))
            s.sendall(json.dumps({"op": op, **fields}).encode() + b"\n")
            line = _read_line(s)
        reply = json.loads(line) if line else {"error": "the relay closed without an answer"}
        if "error" in reply:
            raise ServiceError(reply["error"])
        return reply["result"]

    def list_parameters(self, node: str) -> list[str]:
        return self._ask("list", node=node)

    def get_parameters(self, node: str, names: list[str]) -> dict:
        return self._ask("get", node=node, names=list(names))

    def describe(self, node: str, names: list[str]) -> dict:
        return {n: SimpleNamespace(**d) for n, d in self._ask("describe", node=node, names=list(names)).items()}

    def set_checked(self, node: str, name: str, text: str) -> SetResult:
        """``text`` checked by the relay as ``heli param set`` checks it (:class:`Refusal`), then set."""
        r = self._ask("set_checked", node=node, name=name, text=text)
        if "refused" in r:
            raise Refusal(r["refused"])
        return SetResult(**r)

    def dump(self, node: str) -> dict:
        return self._ask("dump", node=node)
