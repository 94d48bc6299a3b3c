"""Where the benchmarks read real data from: ``$SEMMAP_DATA``, else ``shared/data`` beside the checkout.

The same rule as the library's (:func:`mapping.simulation.ipa_floor.default_data_dir`), reused so that one
place decides it.
"""

from __future__ import annotations

from pathlib import Path

from mapping.simulation.ipa_floor import default_data_dir


def data_root() -> Path:
    """The shared read-only data folder (it may not exist: callers skip or exit with a message)."""
    return default_data_dir()
