"""The priors of a world, for writing a graph agent (a PyTorch GCN or TC-GCN)
against them: the knowledge graph the models train with, the category names' word
vectors, each category's detector and the rooms' object splits."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import _native


@dataclass(frozen=True)
class Priors:
    """A world's constant model inputs, in knowledge-graph node order (53 nodes)."""

    #: The world's name (``v2``, ``anchor-spread``, ...).
    world: str
    #: The graph variant (``mined``, ``drop-edges:0.4``, ``random:2``, ...).
    graph: str
    #: The 53 target categories: node i is ``categories[i]`` (the ``target`` index).
    categories: tuple[str, ...]
    #: The graph's edges ``(i, j)``, ``i < j``.
    edges: tuple[tuple[int, int], ...]
    #: ``[53, 53]`` float32: 1 where an edge joins two nodes (no self loops).
    adjacency: np.ndarray
    #: ``[53, 53]`` float32: Kipf & Welling's Â = D^-1/2 (A + I) D^-1/2, as the
    #: models multiply by it.
    adjacency_normalized: np.ndarray
    #: ``[53, D]`` float32: each category's name vector (``target_vector``'s rows).
    word_vectors: np.ndarray
    #: The detector classes in ``scores`` order (C of them).
    detector_classes: tuple[str, ...]
    #: ``[53]`` int64: each category's own detector in ``scores``, -1 where none.
    detector_index: np.ndarray
    #: Per room, its known (training) categories in this world's layout.
    known: dict[str, tuple[str, ...]]
    #: Per room, its novel (test-only) categories in this world's layout.
    novel: dict[str, tuple[str, ...]]

    def index(self, category: str) -> int:
        """The node index of ``category``."""
        try:
            return self.categories.index(category)
        except ValueError:
            raise ValueError(
                f"unknown category {category!r}; valid categories: {', '.join(self.categories)}"
            ) from None


def priors(
    world: Optional[str] = None,
    *,
    world_file: Optional[str] = None,
    world_seed: int = _native.DEFAULT_WORLD_SEED,
    graph: str = "mined",
    graph_file: Optional[str] = None,
) -> Priors:
    """The priors of ``world`` (default ``v2``) generated from ``world_seed``.

    ``graph`` is one of ``learner train --graph``'s variants (``mined``,
    ``drop-nodes:F``, ``drop-edges:F``, ``full``, ``random[:SEED]``, ``identity``),
    applied to the built-in graph mined from the world's prior corpus, or to
    ``graph_file`` (``sim graph --json``'s format).
    """
    raw = _native.priors(world, world_file, world_seed, graph, graph_file)
    return Priors(
        world=raw["world"],
        graph=raw["graph"],
        categories=tuple(raw["categories"]),
        edges=tuple(tuple(e) for e in raw["edges"]),
        adjacency=raw["adjacency"],
        adjacency_normalized=raw["adjacency_normalized"],
        word_vectors=raw["word_vectors"],
        detector_classes=tuple(raw["detector_classes"]),
        detector_index=raw["detector_index"],
        known={room: tuple(names) for room, names in raw["known"].items()},
        novel={room: tuple(names) for room, names in raw["novel"].items()},
    )
