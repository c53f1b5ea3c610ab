"""Helpers for tests that talk to the graph: an rclpy Context of their own, and graph processes."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

ROOT = Path(__file__).resolve().parent.parent


class RosProbe:
    """A node in its own Context, spun on a background thread; always call close()."""

    def __init__(self, name: str, domain: int | None = None):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._spin, daemon=True)
        self._t.start()

    def _spin(self):
        while not self._stop.is_set() and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.02)

    def call(self, client, request, timeout=10.0, resend: float | None = None):
        """The service's answer; ``resend``: ask again every that many seconds while unanswered (a request
        sent while the reply path is still being discovered can be lost in ROS 2, as heli's ServiceClient
        knows) — only for requests that may safely arrive twice."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {client.srv_name} not available")
        futures = [client.call_async(request)]
        sent = time.monotonic()
        end = sent + timeout
        while not any(f.done() for f in futures):
            if time.monotonic() > end:
                raise TimeoutError(f"no answer from {client.srv_name}")
            if resend is not None and time.monotonic() - sent > resend:
                futures.append(client.call_async(request))
                sent = time.monotonic()
            time.sleep(0.01)
        return next(f for f in futures if f.done()).result()

    def close(self):
        self._stop.set()
        self._t.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


class Proc:
    """A subprocess with its output collected (stdout and stderr together)."""

    def __init__(self, argv: list[str], domain: int | None = None, env: dict | None = None, preexec_fn=None):
        env = dict(os.environ if env is None else env)
        if domain is not None:
            env["ROS_DOMAIN_ID"] = str(domain)
        self.domain = domain
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     env=env, preexec_fn=preexec_fn)
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            if self.proc.poll() is not None or time.monotonic() > end:
                raise AssertionError(f"{text!r} not seen; output:\n" + "".join(self.lines))
            time.sleep(0.05)

    def output(self) -> str:
        return "".join(self.lines)

    def children(self) -> list[int]:
        r = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(self.proc.pid)], capture_output=True, text=True)
        return [int(line.split()[0]) for line in r.stdout.splitlines() if line.strip()]

    def stop(self, timeout: float = 30.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


class Graph(Proc):
    """``heli run <target> ...`` (target sim or hardware)."""

    def __init__(self, *args: str, domain: int | None = None, target: str = "sim"):
        super().__init__([sys.executable, "-m", "heli_bringup", "run", target, *args], domain)


class NodeProc(Proc):
    """One node: ``python -m module --ros-args ...``."""

    def __init__(self, module: str, *ros_args: str, domain: int | None = None, env: dict | None = None):
        super().__init__([sys.executable, "-m", module, "--ros-args", *ros_args], domain, env)


#: A lifecycle transition's label -> the primary state it leads to when it succeeds.
TRANSITION_GOALS = {"configure": "inactive", "activate": "active", "deactivate": "inactive", "cleanup": "unconfigured",
                    "shutdown": "finalized"}


class Lifecycle:
    """A managed node's standard services (lifecycle_msgs ChangeState / GetState), called as ``ros2 lifecycle``
    calls them, through ``probe``; a refusal's reason is the line the node logged (/rosout)."""

    def __init__(self, probe: RosProbe, node: str = "heli_driver"):
        from lifecycle_msgs.srv import ChangeState, GetState

        from heli_bringup.lifecycle_client import LogTail

        self.probe, self.node = probe, node
        self._change = probe.node.create_client(ChangeState, f"/{node}/change_state")
        self._get = probe.node.create_client(GetState, f"/{node}/get_state")
        self.log = LogTail(probe.node)

    def state(self) -> str:
        from lifecycle_msgs.srv import GetState

        return self.probe.call(self._get, GetState.Request(), timeout=30, resend=2.0).current_state.label

    def set(self, label: str) -> tuple[bool, str]:
        """(the transition happened, the reason the node logged if it did not).  Sent again while unanswered (a
        request whose answer is lost to discovery was still carried out): the state afterwards says whether it
        happened (a repeat is refused by the state it reached); a shutdown, whose node then ends, by its answer."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        since = time.time_ns()
        r = self.probe.call(self._change, ChangeState.Request(transition=Transition(label=label)), timeout=30,
                            resend=2.0)
        if label == "shutdown" and r.success:  # finalized: the driver's process ends, nobody answers GetState
            return True, ""
        if self.state() == TRANSITION_GOALS[label]:
            return True, ""
        return False, self.log.reason(self.node, since, lambda: time.sleep(0.05))
