"""Pausing Python's cyclic garbage collector while a large acyclic structure is built.

A metric-cache block is ~10^5 lists and floats (the 51 observation frames of every object). Building one, or parsing
one from its JSON, allocates them all at once, and the allocation bursts trigger collections that traverse the
young containers again and again. Measured: building a block ~20 % faster with the collector paused
(docs/benchmarks.md, "Metric caching"); reading one back (JSON and :class:`ScoringScene`, ~13 ms) 3-5 % faster
(docs/benchmarks.md, "Reading metric caches"). Nothing such a structure holds needs the cyclic collector: its
reference counts free it.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def cyclic_gc_paused() -> Iterator[None]:
    """Disable the cyclic collector for the block; its previous state is restored (nesting is safe)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
