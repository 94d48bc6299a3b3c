"""``semmap train-semantics``, ``semmap train-laser``, ``semmap train-camera``: fit the semantic layer's tables and models."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from mapping.errors import SemmapError


def _base_model(path: Path | None):  # type: ignore[no-untyped-def]
    from mapping.semantics.model import default_semantic_model, load_semantic_model

    return load_semantic_model(path) if path else default_semantic_model()


def _write_model(model, out: Path) -> None:  # type: ignore[no-untyped-def]
    """Written with its categories inline: a relative ``vocabulary`` would not resolve from another folder."""
    data = json.loads(model.to_json())
    data.pop("vocabulary", None)
    data["categories"] = model.categories
    out.write_text(json.dumps(data, indent=1) + "\n")


def _confusion_table(rows: list[list[float]], classes: list[str]) -> dict[str, dict[str, float]]:
    out = {}
    for c, row in zip(classes, rows):
        r = np.round(np.asarray(row, dtype=float), 4)
        r[np.argmax(r)] += 1.0 - r.sum()
        out[c] = {k: float(v) for k, v in zip(classes, r)}
    return out


def register(app: typer.Typer) -> None:
    @app.command("train-semantics")
    def train_semantics(
        tours: Annotated[list[Path], typer.Argument(help="annotated tour folders (tour.jsonl + truth.jsonl)")],
        out: Annotated[Path, typer.Option("--out", help="semantic model JSON to write")] = Path("semantic_model.json"),
        model: Annotated[Path | None, typer.Option("--model", help="base model (default: the shipped one)")] = None,
        pseudo: Annotated[float, typer.Option("--pseudo", min=0.0, help="Dirichlet pseudo-count per cell")] = 1.0,
    ) -> None:
        """Fit the category→appearance factor P(a | C) from tours' truth categories (EM, §IV-C.1)."""
        from mapping.semantics.builtin import default_laser_classifier
        from mapping.semantics.fit_tables import fit_category_appearance, tour_samples

        try:
            base = _base_model(model)
            samples: dict[str, list] = {}
            for t in tours:
                for cat, ev in tour_samples(t, base, laser=default_laser_classifier()).items():
                    samples.setdefault(cat, []).extend(ev)
            table, counts = fit_category_appearance(samples, base, pseudo=pseudo)
            fitted = base.with_tables(category_appearance=table, provenance={
                "category_appearance": f"semmap train-semantics on {len(tours)} tours", "samples": counts})
        except SemmapError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        _write_model(fitted, out)
        for c, row in table.items():
            typer.echo(f"{c:16s} n={counts[c]:5d}  " + "  ".join(f"{a}={v:.3f}" for a, v in row.items()))
        typer.echo(f"-> {out}")

    @app.command("train-laser")
    def train_laser_cmd(
        data: Annotated[Path, typer.Option("--data", help="shared data folder holding ipa_room_segmentation/")],
        out: Annotated[Path, typer.Option("--out", help="classifier JSON")] = Path("laser_classifier.json"),
        scans: Annotated[int, typer.Option("--scans", min=10, help="scans per map")] = 300,
        seed: Annotated[int, typer.Option("--seed")] = 0,
        report: Annotated[Path | None, typer.Option("--report", help="held-out report JSON")] = None,
        update_model: Annotated[Path | None, typer.Option("--update-model", help="write the held-out confusion "
                                                          "into this semantic model file")] = None,
    ) -> None:
        """Train the laser scene classifier (generated floors + ipa training maps); test on held-out ipa maps."""
        from mapping.semantics.laser_training import train_laser

        try:
            clf, rep = train_laser(data, per_map=scans, seed=seed)
        except SemmapError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        clf.save(out)
        if report is not None:
            report.write_text(rep.model_dump_json(indent=1) + "\n")
        if update_model is not None:
            m = _base_model(update_model)
            m = m.with_tables(confusion={"laser": _confusion_table(rep.confusion, rep.classes)},
                              provenance={"confusion.laser": f"held-out ipa maps, {rep.test_scans} scans ({clf.meta['command']})"})
            update_model.write_text(m.to_json())
        typer.echo(f"held-out: accuracy {rep.accuracy:.3f}, room vs hallway {rep.room_vs_hallway_accuracy:.3f} "
                   f"on {rep.test_scans} scans; confusion (rows true {rep.classes}): {rep.confusion} -> {out}")

    @app.command("train-camera")
    def train_camera_cmd(
        folder: Annotated[Path, typer.Argument(help="DIR/<class>/*.png|jpg, class = appearance class")],
        out: Annotated[Path, typer.Option("--out", help="classifier JSON")] = Path("camera_classifier.json"),
        holdout: Annotated[float, typer.Option("--holdout", min=0.0, max=0.9, help="share of each class's images "
                                               "held out to measure the confusion")] = 0.25,
        seed: Annotated[int, typer.Option("--seed")] = 0,
        update_model: Annotated[Path | None, typer.Option("--update-model", help="write the held-out confusion "
                                                          "into this semantic model file")] = None,
    ) -> None:
        """Train the CRFH-like camera scene classifier on labelled image folders (no indoor model ships)."""
        from mapping.semantics.crfh import camera_confusion, labelled_folder, split_holdout, train_camera

        try:
            pairs = labelled_folder(folder)
            train, test = split_holdout(pairs, fraction=holdout, rng=np.random.default_rng(seed))
            clf = train_camera(folder, pairs=train)
            m = _base_model(update_model) if update_model is not None else None
            if m is not None and sorted(m.appearance_classes) != clf.classes:
                raise SemmapError(f"{folder}: classes {clf.classes} differ from the model's {m.appearance_classes}")
        except SemmapError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        clf.save(out)
        msg = f"{len(train)} training images, classes {clf.classes} -> {out}"
        if test:
            counts = camera_confusion(clf, test)
            rows = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
            msg += f"; held-out ({len(test)} images) accuracy {np.trace(counts) / counts.sum():.3f}, " \
                   f"confusion (rows true) {rows.round(3).tolist()}"
            if m is not None:
                order = [clf.classes.index(c) for c in m.appearance_classes]
                table = _confusion_table(rows[np.ix_(order, order)].tolist(), list(m.appearance_classes))
                m = m.with_tables(confusion={"camera": table}, provenance={
                    "confusion.camera": f"held-out {len(test)} images of {folder} (semmap train-camera)"})
                update_model.write_text(m.to_json())  # type: ignore[union-attr]
        typer.echo(msg + "; use it with config semantics.camera_classifier")
