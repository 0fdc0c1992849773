"""A built schedule's per-tick columns, computed on access (ROS-free): nothing is
materialised per tick, so a schedule's memory grows with its plan's points, never with its
duration (:class:`~tmkit_executor.stream.Schedule`'s ``times``, ``positions``, ...)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["TickColumn", "TickTimes"]


class TickColumn:
    """One per-tick quantity of ``n`` ticks, computed on access (int, slice or index array):
    item ``field_`` of ``tick(k)`` (``width`` values, or one when None)."""

    def __init__(self, n: int, tick: Callable[[int], tuple], field_: int, width: int | None, dtype):
        self._n = n
        self._tick = tick
        self._f = field_
        self._w = width
        self._dtype = dtype

    def __len__(self) -> int:
        return self._n

    @property
    def shape(self) -> tuple[int, ...]:
        return (self._n,) if self._w is None else (self._n, self._w)

    def __getitem__(self, key):
        if isinstance(key, tuple):
            rows, rest = key[0], key[1:]
            base = np.asarray(self[rows])
            if isinstance(rows, (int, np.integer)):
                return base[rest]
            return base[(slice(None), *rest)]
        if isinstance(key, (int, np.integer)):
            k = int(key)
            if k < 0:
                k += self._n
            if not 0 <= k < self._n:
                raise IndexError(f"tick {key} out of range 0..{self._n - 1}")
            return self._tick(k)[self._f]
        if isinstance(key, slice):
            ks = range(*key.indices(self._n))
        else:
            arr = np.asarray(key)
            if arr.dtype == bool:
                arr = np.flatnonzero(arr)
            ks = [int(k) + (self._n if k < 0 else 0) for k in arr.reshape(-1)]
        vals = [self[int(k)] for k in ks]
        if not vals:
            return np.zeros((0,) if self._w is None else (0, self._w), dtype=self._dtype)
        return np.array(vals, dtype=self._dtype)

    def __array__(self, dtype=None, copy=None):
        a = self[slice(None)]
        return a if dtype is None else a.astype(dtype)

    def __iter__(self):
        for k in range(self._n):
            yield self[k]


class TickTimes:
    """The times of ``n`` ticks at ``rate``, computed on access (``k / rate``; int, slice or index array)."""

    def __init__(self, n: int, rate: float):
        self._n = n
        self._rate = rate

    def __len__(self) -> int:
        return self._n

    @property
    def shape(self) -> tuple[int, ...]:
        return (self._n,)

    def __getitem__(self, key):
        n = self._n
        if isinstance(key, (int, np.integer)):
            k = int(key) + (n if key < 0 else 0)
            if not 0 <= k < n:
                raise IndexError(f"tick {key} out of range 0..{n - 1}")
            return k / self._rate
        ks = np.arange(n)[key]
        return ks.astype(np.float64) / self._rate

    def __array__(self, dtype=None, copy=None):
        a = self[slice(None)]
        return a if dtype is None else a.astype(dtype)

    def __iter__(self):
        for k in range(self._n):
            yield k / self._rate
