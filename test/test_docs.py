"""The repository's own documentation stays true to the code."""

from __future__ import annotations

from launch_scripts.graph import docs


def test_architecture_doc_has_the_current_graph_nodes_and_topics():
    text = docs.DOC.read_text()
    assert docs.render(text, docs.sections()) == text, 'docs/architecture.md is stale: make docs'
