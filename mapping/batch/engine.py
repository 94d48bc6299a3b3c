"""The one way semmap reaches its distributed engine: a Dask client, local by default.

``DistributedConfig.scheduler`` is the single setting that points work at an existing cluster
(``tcp://host:8786``); without it a :class:`distributed.LocalCluster` of ``workers`` processes is
started on loopback only, with no dashboard (nothing listens beyond 127.0.0.1), and torn down on exit.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from mapping.config import DistributedConfig

#: Environment override of ``DistributedConfig.scheduler`` (what docker-compose sets).
SCHEDULER_ENV = "SEMMAP_SCHEDULER"


# The scheduler always serves /health and /metrics over HTTP, dashboard or not, on port 8787 unless told otherwise:
# a second cluster (or anything else on 8787) makes it warn and move. Any free loopback port instead.
LOOPBACK_HTTP = {"dashboard_address": "127.0.0.1:0"}


def scheduler_address(cfg: DistributedConfig) -> str | None:
    """The configured scheduler, else ``$SEMMAP_SCHEDULER``, else None (= start a local cluster)."""
    return cfg.scheduler or os.environ.get(SCHEDULER_ENV) or None


@contextmanager
def engine_client(cfg: DistributedConfig | None = None) -> Iterator["distributed.Client"]:  # type: ignore[name-defined] # noqa: F821
    """A connected :class:`distributed.Client`; the local cluster (if one was started) closes with it."""
    from distributed import Client, LocalCluster

    cfg = cfg or DistributedConfig()
    address = scheduler_address(cfg)
    if address is not None:
        with Client(address, timeout="30s") as client:
            yield client
        return
    with LocalCluster(
        n_workers=cfg.workers,
        threads_per_worker=cfg.threads_per_worker,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        memory_limit=cfg.memory_limit,
        scheduler_kwargs=LOOPBACK_HTTP,
    ) as cluster, Client(cluster) as client:
        yield client
