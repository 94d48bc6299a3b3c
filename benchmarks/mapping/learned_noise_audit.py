"""The consecutive audit (:mod:`benchmarks.mapping.consecutive_audit`) with each log's learned odometry noise
(``nodes.register_learned_noise``, :mod:`mapping.filter.odometry_noise`): the chain alone, plus the robust scale of
the strict matches' residuals over the motion model per axis at the end of the log (issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.learned_noise_audit --logs fr-clinic,intel \\
        --set nodes.register_learned_noise=relaxed --set nodes.register_odometry_chi2=16.3 ... --out PATH

Takes consecutive_audit's arguments; writes its OUT.json / OUT.md and OUT_noise.json (per log: the scale, the
residuals held, the edges by source).
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import benchmarks.mapping.consecutive_audit as consecutive_audit
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.filter.node_store import NodeStore

_learned: dict[str, dict] = {}  # type: ignore[type-arg]


class _RecordingStore(NodeStore):
    """A NodeStore that keeps a reference to the newest instance, so the log's learned noise can be read."""

    newest: NodeStore | None = None

    def __init__(self, config: SemmapConfig) -> None:
        super().__init__(config)
        _RecordingStore.newest = self


def _chain(path: Path, config: SemmapConfig) -> consecutive_audit.Chain:
    c = _audited_chain(path, config)
    noise = _RecordingStore.newest.noise  # type: ignore[union-attr]
    scale = noise.scale()
    _learned[path.name] = {"scale_x_y_theta": None if scale is None else [float(v) for v in scale],
                           "residuals": noise.count, "sources": dict(Counter(c.sources))}
    print(f"{path.name}: learned scale x/y/θ {_learned[path.name]['scale_x_y_theta']}, "
          f"{noise.count} strict residuals, sources {_learned[path.name]['sources']}", flush=True)
    return c


_audited_chain = consecutive_audit.chain


def main() -> None:
    consecutive_audit.NodeStore = _RecordingStore  # type: ignore[misc]
    consecutive_audit.chain = _chain  # type: ignore[assignment]
    consecutive_audit.main()
    out = next((sys.argv[i + 1] for i, a in enumerate(sys.argv) if a == "--out"), None)
    if out is not None:
        write_results(Path(out).with_name(Path(out).name + "_noise.json"), _learned)


if __name__ == "__main__":
    main()
