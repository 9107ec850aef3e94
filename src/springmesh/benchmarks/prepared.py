"""Prepared: a solver or peer set up on a scene and warmed up, ready to be timed."""

from __future__ import annotations


class Prepared:
    """A solver set up on a scene, its first step and warm-up done: `advance(k)` runs k more steps, `row` holds
    what is known before timing (build time, first step, substeps), `finish()` adds what is read after it, and
    `sample()`, where given, returns (node heights [m], the load's height [m]) now."""

    def __init__(self, row: dict, advance, finish=None, sample=None):
        self.row = row
        self.advance = advance
        self.finish = finish or (lambda: {})
        self.sample = sample
