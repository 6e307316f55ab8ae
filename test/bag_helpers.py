"""Bag helpers shared by the tests."""

from __future__ import annotations

from pathlib import Path

from launch_scripts.bags.reader import read_raw


def payloads_by_topic(bag: Path) -> dict[str, list[bytes]]:
    """Topic -> the CDR payloads of its messages, in bag order."""
    out: dict[str, list[bytes]] = {}
    for topic, _, _, raw in read_raw(bag):
        out.setdefault(topic, []).append(raw)
    return out
