"""Another ROS graph in the run's domain: how long to look, and how to say it (no rclpy here:
the live runner decides before it imports rclpy)."""

from __future__ import annotations

import os
from typing import Mapping, Protocol


class Publishers(Protocol):
    """What discovery shows of a topic (an rclpy Node, or what a look saw)."""

    def count_publishers(self, topic: str) -> int: ...


class Seen:
    """What a look saw (``{topic: publishers}``), asked as a Node is asked."""

    def __init__(self, publishers: Mapping[str, int]) -> None:
        self.publishers = dict(publishers)

    def count_publishers(self, topic: str) -> int:
        return self.publishers.get(topic, 0)


FOREIGN_LOOK = 1.0   # [s] how long discovery may take before another graph is looked for


class ForeignGraphError(RuntimeError):
    """Another graph publishes this graph's topics in the same ROS domain."""


def foreign_graph(node: Publishers, expected: dict[str, int]) -> str | None:
    """Why another graph is in this domain, or None: ``expected`` is topic -> publishers of
    this run. The text names the domain and how to choose another one."""
    domain = int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    for topic, n in expected.items():
        have = node.count_publishers(topic)
        if have > n:
            other = 1 + (domain % 100)
            return (f'another ROS graph is running in ROS_DOMAIN_ID={domain}: {topic} has {have} '
                    f'publishers, this run {n}; stop it or run this one in another domain '
                    f'(e.g. ROS_DOMAIN_ID={other} fsw-cell run ...)')
    return None


def refuse_foreign_graph(node: Publishers, expected: dict[str, int]) -> None:
    """Refuse to run next to another graph (:func:`foreign_graph`): its messages would reach
    this run's nodes and recorder."""
    text = foreign_graph(node, expected)
    if text is not None:
        raise ForeignGraphError(text)
