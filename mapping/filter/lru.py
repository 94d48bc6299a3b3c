"""A bounded cache that forgets the least recently stored entry (the shared evidence's caches)."""

from __future__ import annotations

from collections import OrderedDict


class Lru(OrderedDict):  # type: ignore[type-arg]
    """``put`` stores and marks most recent, evicting the oldest beyond ``size``; ``get`` does not reorder."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def put(self, key: object, value: object) -> None:
        self[key] = value
        self.move_to_end(key)
        while len(self) > self.size:
            self.popitem(last=False)
