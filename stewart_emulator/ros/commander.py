"""One commander per input: the publisher a node obeys, and everyone else counted and named.

A motion base obeys one host.  On DDS anyone in the domain may publish on a node's input
topic (a stray test node, a second simulator, a replay started by mistake), and this Fast DDS
build has no security plugins to keep them off, so each node guards its own input:
:class:`Commander` admits the messages of one publishing *node* -- the one named by the
node's ``source`` parameter (fully qualified, ``/command_node``, ``/sim2/cueing_node``), or,
with ``source`` empty, the first whose message the node took -- and ignores every other
publisher's, counted per publisher, named once in the log (node name and namespace), and
reported on ``/diagnostics`` (WARN while one publishes) and in ``run``'s table and JSON.

Messages carry their publisher's GID (:mod:`stewart_emulator.ros.identity`); the ROS graph
names the node of a GID (``get_publishers_info_by_topic``).  The commander's GIDs are
admitted by a set lookup (about 0.1 us a message); an unknown GID costs one graph query.

Where the GID cannot be read (rclpy's own executors, :func:`identity.probe` failed) the
commander cannot tell publishers apart: it admits input only while exactly one node
publishes on the topic and refuses it all while more do (``ambiguous``), an ERROR on
``/diagnostics``: nothing a second publisher sends can move the platform.

Handover is explicit only: :meth:`hand_over` to a node that publishes on the topic now
(refused with a reason otherwise).  What the node does at a handover (the emulator's
cross-fade) is the node's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

from stewart_emulator.errors import ConfigError
from stewart_emulator.ros.identity import gid_of

#: A publisher counts as publishing now (WARN) while its newest ignored message is this recent.
ACTIVE_S = 1.0
#: Least time between two graph queries for the same unknown GID (s).
LOOKUP_EVERY_S = 0.25


@dataclass
class Ignored:
    """What one ignored publisher sent: its name (or GID), messages, newest arrival (s)."""

    name: str
    messages: int = 0
    last_s: float = 0.0
    topics: set = field(default_factory=set)


def validate_source(value: str) -> str:
    """A ``source`` parameter: empty, or a fully qualified node name (``/ns/name``)."""
    value = str(value).strip()
    if value and (not value.startswith("/") or value.endswith("/") or " " in value):
        raise ConfigError(f"source must be a fully qualified node name such as /command_node "
                          f"(or empty: the first publisher), got {value!r}")
    return value


class Commander:
    """The one publishing node a node obeys on ``topics`` (resolved names).

    Parameters
    ----------
    node : the rclpy node that subscribes (its graph names publishers; its logger says who
        is ignored).
    topics : the input topics this commander covers (one node publishes them all: the
        emulator's three platform topics for the IMU).
    source : fully qualified name of the node to obey; empty: the first whose message is
        taken.
    what : what the input is, for the log (``setpoints``, ``platform motion``).
    """

    def __init__(self, node, topics: Sequence[str], source: str = "",
                 what: str = "messages") -> None:
        self._node = node
        self.topics = list(topics)
        self.what = what
        self.source = validate_source(source)
        #: the node obeyed (None until the first message, with ``source`` empty)
        self.name: str | None = self.source or None
        self._gids: set[bytes] = set()
        self._names: dict[bytes, str | None] = {}
        self._looked_up: dict[bytes, float] = {}
        self.ignored: dict[str, Ignored] = {}
        self.admitted = 0
        self.unidentified = 0  # messages without a GID (rclpy's executors)
        self.ambiguous = 0  # ... refused because more than one node published
        self.handovers = 0
        self._publishers_checked_s = -1.0
        self._publisher_nodes = 0

    # -- per message ----------------------------------------------------------------------
    def admit(self, topic: str, info) -> bool:
        """True when the message (its rmw info dict) comes from the commander."""
        gid = info.get("publisher_gid") if isinstance(info, dict) else None
        if gid is None:
            return self._admit_unidentified(topic)
        if gid in self._gids:
            self.admitted += 1
            return True
        name = self._name_of(topic, gid)
        if self.name is None and name is not None:
            self.name = name  # the first publisher whose message was taken
            self._node.get_logger().info(f"obeying {name} for {self.what} on {topic}")
        if name is not None and name == self.name:
            self._gids.add(gid)
            self.admitted += 1
            return True
        self._ignore(topic, name or f"gid {gid.hex()}")
        return False

    def _name_of(self, topic: str, gid: bytes) -> str | None:
        """The fully qualified node name of a publisher GID (None while the graph does not
        know it yet: looked up again at most every :data:`LOOKUP_EVERY_S`)."""
        name = self._names.get(gid)
        if name is not None:
            return name
        now = time.monotonic()
        if now - self._looked_up.get(gid, -1e9) < LOOKUP_EVERY_S:
            return None
        self._looked_up[gid] = now
        for ep in self._node.get_publishers_info_by_topic(topic):
            key = gid_of(ep.endpoint_gid)
            full = _full_name(ep.node_namespace, ep.node_name)
            self._names[key] = full
        return self._names.get(gid)

    def _ignore(self, topic: str, who: str) -> None:
        rec = self.ignored.get(who)
        if rec is None:
            rec = self.ignored[who] = Ignored(who)
            self._node.get_logger().warning(
                f"ignoring {self.what} from {who} on {topic}: this node obeys "
                f"{self.name or '(nobody yet)'} (hand over by setting the parameter 'source')")
        rec.messages += 1
        rec.last_s = time.monotonic()
        rec.topics.add(topic)

    def _admit_unidentified(self, topic: str) -> bool:
        """No GID: admit only while exactly one node publishes on ``topic`` (checked at most
        every 0.2 s from the graph)."""
        self.unidentified += 1
        now = time.monotonic()
        if now - self._publishers_checked_s > 0.2:
            self._publishers_checked_s = now
            nodes = {_full_name(ep.node_namespace, ep.node_name)
                     for ep in self._node.get_publishers_info_by_topic(topic)}
            if self.name is None and len(nodes) == 1:
                self.name = next(iter(nodes))
            if len(nodes) > 1 and self._publisher_nodes <= 1:
                self._node.get_logger().error(
                    f"{len(nodes)} nodes publish {self.what} on {topic} "
                    f"({', '.join(sorted(nodes))}) and this executor cannot tell their "
                    "messages apart: all refused until one is left")
            self._publisher_nodes = len(nodes)
            if self.source and nodes and self.source not in nodes:
                self._publisher_nodes = 2  # only others publish: refuse
        if self._publisher_nodes > 1:
            self.ambiguous += 1
            return False
        self.admitted += 1
        return True

    # -- handover -------------------------------------------------------------------------
    def publishers(self) -> set[str]:
        """The nodes that publish on this commander's topics now (from the graph)."""
        return {_full_name(ep.node_namespace, ep.node_name)
                for t in self.topics for ep in self._node.get_publishers_info_by_topic(t)}

    def hand_over(self, name: str) -> None:
        """Obey ``name`` from now on; raises ConfigError (nothing changed) when it is no
        fully qualified name or publishes on none of the topics."""
        name = validate_source(name)
        if not name:
            raise ConfigError("a handover names the node to obey (source cannot be emptied "
                              "at run time: handover is explicit)")
        if name == self.name:
            return
        live = self.publishers()
        if name not in live:
            raise ConfigError(f"cannot hand over to {name}: it publishes nothing on "
                              f"{', '.join(self.topics)} (publishers now: "
                              f"{', '.join(sorted(live)) or 'none'})")
        old = self.name
        self.source = self.name = name
        self._gids.clear()
        self.ignored.pop(name, None)
        self.handovers += 1
        self._node.get_logger().info(f"{self.what}: handed over from {old or 'nobody'} "
                                     f"to {name}")

    def on_set_parameters(self, params):
        """A node's parameter callback for ``source`` alone: hands over, or refuses with the
        reason (a node with parameters of its own calls :meth:`hand_over` itself)."""
        from stewart_emulator.errors import StewartError
        from stewart_emulator.ros.node_base import accept, refuse

        for p in params:
            if p.name == "source":
                try:
                    self.hand_over(str(p.value))
                except StewartError as exc:
                    return refuse(str(exc))
        return accept()

    # -- reporting ------------------------------------------------------------------------
    def active_rogues(self, within_s: float = ACTIVE_S) -> list[str]:
        """The ignored publishers that sent something within ``within_s``."""
        now = time.monotonic()
        return sorted(r.name for r in self.ignored.values() if now - r.last_s <= within_s)

    def values(self, prefix: str = "") -> dict:
        """Diagnostics values: the commander, the ignored publishers and their counts."""
        return {f"{prefix}commander": self.name or "",
                f"{prefix}ignored_messages": sum(r.messages for r in self.ignored.values()),
                f"{prefix}ignored_publishers": ", ".join(
                    f"{r.name}: {r.messages}" for r in sorted(self.ignored.values(),
                                                              key=lambda r: r.name)),
                f"{prefix}refused_unidentified": self.ambiguous,
                f"{prefix}handovers": self.handovers}

    def level(self) -> tuple[int, str] | None:
        """``(level, message)`` for ``/diagnostics`` while others publish (WARN) or input is
        refused as ambiguous (ERROR); None otherwise.  Levels as DiagnosticStatus."""
        if self._publisher_nodes > 1 and self.ambiguous:
            return 2, f"{self.what}: several publishers and no way to tell them apart"
        rogues = self.active_rogues()
        if rogues:
            return 1, f"ignoring {self.what} from {', '.join(rogues)}"
        return None


def _full_name(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"
