"""Seeded sensor noise drawn in blocks ahead: :class:`NoiseBlocks`.

A sensor model that adds a few normal draws to its reading every tick (the Panda backends' fingertip force sensors,
the slip camera's tracking) takes them from a block drawn ahead, in the stream's order, so that a tick pays no draw of
its own: as one flat list of floats for sums on floats (floats are no objects the garbage collector tracks, where a
list per draw would be many), and as the block's array for a consumer that wants a draw as an array.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NoiseBlocks"]


class NoiseBlocks:
    """``scale`` times standard normal draws of ``shape`` from ``rng``, ``block`` draws drawn at a time.

    :meth:`take` gives the next draw's values as a flat list of floats, :meth:`take_array` the next one as an array of
    ``shape`` (a view of the block); both move the same stream on, one draw each. The first block is drawn at the first
    take.
    """

    def __init__(self, rng: np.random.Generator, shape: tuple[int, ...], scale: float, block: int) -> None:
        self.rng, self.shape, self.scale, self.block = rng, tuple(shape), float(scale), int(block)
        self.size = math.prod(self.shape)
        self._array = np.empty((0, *self.shape))
        self._flat: list[float] = []
        self._k = self.block  # draws handed out of the current block

    def take(self) -> list[float]:
        """The next draw's ``size`` values (row-major), as floats."""
        i = self._next() * self.size
        return self._flat[i:i + self.size]

    def take_array(self) -> np.ndarray:
        """The next draw as an array of ``shape``."""
        return self._array[self._next()]

    def _next(self) -> int:
        if self._k == self.block:
            self._array = self.rng.standard_normal((self.block, *self.shape)) * self.scale
            self._flat = self._array.reshape(-1).tolist()
            self._k = 0
        self._k += 1
        return self._k - 1
