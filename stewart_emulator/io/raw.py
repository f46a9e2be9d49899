"""Raw messages of one topic, as any storage hands them to the decoder."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RawTopic:
    """Serialised messages of one topic in storage order.

    Attributes
    ----------
    msgtype : ``pkg/msg/Type``.
    log_ns : receive (log) times, ns since the epoch.
    data : payloads: CDR for ROS 2 storages, ROS 1 serialisation when ``ros1`` is set.
    ros1 : the rosbags type store that deserialises ROS 1 payloads (None for CDR).
    """

    msgtype: str
    log_ns: list = field(default_factory=list)
    data: list = field(default_factory=list)
    ros1: object = None

    def extend(self, other: "RawTopic") -> None:
        """Append ``other``'s messages (a later file of a split bag)."""
        self.log_ns.extend(other.log_ns)
        self.data.extend(other.data)


__all__ = ["RawTopic"]
