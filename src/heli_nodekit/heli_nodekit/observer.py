"""What the two observers (the recorder and the live view) share: subscriptions read without a callback per
message, and the parameters of another node fetched through its standard services."""

from __future__ import annotations

import time
from operator import itemgetter

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node

from heli_msgs_py.interface import message_class, take_all

__all__ = ["RawReader", "parameter_clients", "fetch_parameters"]


def _untaken(_msg) -> None:
    """A RawReader's subscriptions have no executor: :meth:`RawReader.take` reads them."""


class RawReader:
    """Raw (CDR) subscriptions on a node of their own, ``name``, in ``owner``'s context, that no executor
    spins: no callback runs per message; :meth:`take` reads what arrived, in receive order across topics."""

    def __init__(self, owner: Node, name: str):
        self.node = Node(name, context=owner.context, use_global_arguments=False, start_parameter_services=False,
                         enable_rosout=False)
        self.subs: dict[str, object] = {}

    def subscribe(self, topic: str, type_name: str, qos):
        self.subs[topic] = self.node.create_subscription(message_class(type_name), topic, _untaken, qos, raw=True)
        return self.subs[topic]

    def unsubscribe(self, topic: str) -> None:
        self.node.destroy_subscription(self.subs.pop(topic))

    def take(self) -> list[tuple[int, int, str, bytes]]:
        """``(received ns, source ns, topic, data)`` of everything the subscriptions hold, in receive order
        (stable: each topic stays in its order)."""
        batch = []
        for topic, sub in self.subs.items():
            batch += [(info["received_timestamp"] or time.time_ns(), info["source_timestamp"], topic, data)
                      for data, info in take_all(sub)]
        batch.sort(key=itemgetter(0))
        return batch

    def destroy(self) -> None:
        self.node.destroy_node()


def parameter_clients(node: Node, target: str):
    """``(list_parameters, get_parameters)`` clients of node ``target``."""
    return (node.create_client(ListParameters, f"/{target}/list_parameters"),
            node.create_client(GetParameters, f"/{target}/get_parameters"))


def fetch_parameters(lister, getter, done) -> None:
    """Every parameter of a node: its names (``lister``), then their values (``getter``); ``done(names,
    values)`` (rcl_interfaces ParameterValue messages) runs on the executor once both have answered."""

    def on_names(future) -> None:
        names = sorted(future.result().result.names)
        getter.call_async(GetParameters.Request(names=names)).add_done_callback(
            lambda f: done(names, f.result().values))

    lister.call_async(ListParameters.Request()).add_done_callback(on_names)
