"""Rich tables of the evaluation results (the CLI prints them; ``--json`` prints the models instead)."""

from __future__ import annotations

from rich.table import Table

from mapping.evaluation.map_metrics import MapMetrics
from mapping.evaluation.relations import ErrorStats, RelationsError
from mapping.evaluation.trajectory_error import TrajectoryError


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100.0 * v:.1f}"


def map_metrics_tables(m: MapMetrics) -> list[Table]:
    """Overall scores with the ground-truth ceiling, then Table II-style rows by category type (in %)."""
    overall = Table(
        title=f"Semantic map vs truth: {m.nodes} nodes, {m.map_regions} map / {m.true_regions} true regions"
    )
    for col in ("metric", "map", "ground truth (ceiling)"):
        overall.add_column(col, justify="right" if col != "metric" else "left")
    overall.add_row("topological error % (§V-A)", _pct(m.topology.topological_error), _pct(m.ceiling.topological_error))
    overall.add_row("compactness S_c % (eq. 13)", _pct(m.topology.compactness), _pct(m.ceiling.compactness))
    overall.add_row("close pairs N_t (< 1 m)", str(m.topology.close_pairs), str(m.ceiling.close_pairs))
    overall.add_row("segmentation accuracy % (§V-C)", _pct(m.segmentation_accuracy), "–")
    overall.add_row("semantic accuracy % (§V-D)", _pct(m.semantic_accuracy), "–")

    accuracy = Table(title="Accuracy by region type (%, Table II)")
    for col in ("type", "regions", "nodes", "segmentation", "semantic"):
        accuracy.add_column(col, justify="left" if col == "type" else "right")
    for c in m.by_category:
        accuracy.add_row(
            c.category, str(c.regions), str(c.nodes), _pct(c.segmentation_accuracy), _pct(c.semantic_accuracy)
        )

    topology = Table(title="Close pairs touching each region type (%)")
    for col in ("type", "pairs", "topo error", "S_c", "ceiling error", "ceiling S_c"):
        topology.add_column(col, justify="left" if col == "type" else "right")
    for c in m.by_category:
        topology.add_row(
            c.category,
            str(c.topology.close_pairs),
            _pct(c.topology.topological_error),
            _pct(c.topology.compactness),
            _pct(c.ceiling.topological_error),
            _pct(c.ceiling.compactness),
        )
    return [overall, accuracy, topology]


def _stats_row(table: Table, name: str, s: ErrorStats, fmt: str) -> None:
    table.add_row(name, *("–" if v is None else format(v, fmt) for v in (s.mean, s.std, s.max, s.rms)))


def relations_table(r: RelationsError) -> Table:
    """Kümmerle et al. 2009 relations error: translation (m) and rotation (deg)."""
    title = f"Relations error: {r.used}/{r.relations} used, {r.missing} missing, {r.interpolated} interpolated"
    t = Table(title=title)
    for col in ("error", "mean", "std", "max", "rms"):
        t.add_column(col, justify="left" if col == "error" else "right")
    _stats_row(t, "translation (m)", r.translation_m, ".4f")
    _stats_row(t, "rotation (deg)", r.rotation_deg, ".3f")
    return t


def trajectory_table(e: TrajectoryError) -> Table:
    """ATE (after SE(2) alignment) and RPE of a trajectory against a tour's truth."""
    t = Table(title=f"Trajectory vs truth: {e.matched}/{e.estimated} poses matched, {e.missing} missing")
    for col in ("error", "mean", "std", "max", "rms"):
        t.add_column(col, justify="left" if col == "error" else "right")
    _stats_row(t, "ATE translation (m)", e.ate.translation_m, ".4f")
    _stats_row(t, "ATE rotation (deg)", e.ate.rotation_deg, ".3f")
    _stats_row(t, f"RPE/{e.rpe.delta:g} {e.rpe.unit} translation (m)", e.rpe.translation_m, ".4f")
    _stats_row(t, f"RPE/{e.rpe.delta:g} {e.rpe.unit} rotation (deg)", e.rpe.rotation_deg, ".3f")
    return t
