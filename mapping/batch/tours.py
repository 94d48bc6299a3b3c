"""Batch mapping: many tours, one Dask task each, the same maps ``semmap map`` writes.

Each task runs :func:`mapping.pipeline.map_path` and :func:`mapping.map_export.semantic_map` in a
worker process, exactly as the single-process command does, and writes ``<out>/<name>.json``. The
config travels as JSON (pydantic validates it again on the worker), so a worker on another machine
runs with the same parameters; a tour that fails reports its error and the others still finish.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path

from pydantic import BaseModel

from mapping.config import DistributedConfig, SemmapConfig

#: File inputs ``map-batch`` picks up inside a folder (tour archives, CARMEN logs, bags).
INPUT_SUFFIXES = (".tar.gz", ".tgz", ".zip", ".log", ".clf", ".gfs", ".bag", ".mcap")


class TourResult(BaseModel):
    """What one task reports back: where the map went, its size, and its wall time on the worker."""

    input: str
    output: str | None
    nodes: int = 0
    regions: int = 0
    seconds: float = 0.0
    worker: str = ""
    error: str | None = None


def tour_inputs(folders: Iterable[str | Path]) -> list[Path]:
    """Tours named by ``folders``: a tour folder itself, else its tour sub-folders and input files, sorted."""
    found: list[Path] = []
    for folder in map(Path, folders):
        if (folder / "tour.jsonl").is_file() or folder.is_file():
            found.append(folder)
            continue
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such tour folder")
        for child in sorted(folder.iterdir()):
            if child.is_dir() and (child / "tour.jsonl").is_file():
                found.append(child)
            elif child.is_file() and child.name.endswith(INPUT_SUFFIXES):
                found.append(child)
    return found


def output_name(path: Path) -> str:
    """``tour_03/`` -> ``tour_03.json``; ``run.tar.gz`` -> ``run.json``."""
    name = path.name
    for suffix in INPUT_SUFFIXES:
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return name + ".json"


def map_one(path: str, out: str, config_json: str, pose_source: str = "odom") -> TourResult:
    """Worker side of one tour: map it and write its semantic-map JSON (the ``semmap map`` output)."""
    import os

    from mapping.errors import SemmapError
    from mapping.map_export import semantic_map
    from mapping.pipeline import map_path
    from mapping.semantic_map import write_map

    cfg = SemmapConfig.model_validate_json(config_json)
    start = time.perf_counter()
    worker = f"{os.uname().nodename}:{os.getpid()}"
    try:
        mapper, digest = map_path(path, config=cfg, pose_source=pose_source)  # type: ignore[arg-type]
    except (SemmapError, OSError) as exc:
        return TourResult(input=path, output=None, error=str(exc), worker=worker)
    if not mapper.nodes:
        return TourResult(input=path, output=None, error=f"{path}: no scans with odometry to map", worker=worker)
    doc = semantic_map(mapper, input_digest=digest)
    write_map(out, doc)
    return TourResult(
        input=path, output=out, nodes=len(doc.nodes), regions=len(doc.regions),
        seconds=time.perf_counter() - start, worker=worker,
    )  # fmt: skip


def map_batch(
    inputs: list[Path],
    out_dir: str | Path,
    *,
    client: "distributed.Client",  # type: ignore[name-defined] # noqa: F821
    config: SemmapConfig | None = None,
    pose_source: str = "odom",
    done: Callable[[TourResult], None] | None = None,
) -> list[TourResult]:
    """Map every input on ``client``'s workers; results in input order (``done`` is called as each ends)."""
    from distributed import as_completed

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = [output_name(p) for p in inputs]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})[0]
        raise ValueError(f"two inputs would both write {out / dup}; map them into different --out folders")
    # Where a map is computed does not change it: the ``distributed`` section is reset to its defaults
    # so the provenance (which records the full config) matches a single-process ``semmap map``.
    cfg_json = (config or SemmapConfig()).model_copy(update={"distributed": DistributedConfig()}).model_dump_json()
    # Paths are resolved so that workers started elsewhere (another cwd) find the same files.
    futures = [
        client.submit(map_one, str(p.resolve()), str((out / n).resolve()), cfg_json, pose_source, pure=False)
        for p, n in zip(inputs, names)
    ]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[TourResult | None] = [None] * len(futures)
    for fut in as_completed(futures):
        try:
            res = fut.result()
        except Exception as exc:  # a worker died or the task raised something unexpected
            res = TourResult(input=str(inputs[index[fut.key]]), output=None, error=f"{type(exc).__name__}: {exc}")
        results[index[fut.key]] = res
        if done is not None:
            done(res)
    return [r for r in results if r is not None]
