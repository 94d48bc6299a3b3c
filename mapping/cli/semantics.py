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


def _write_laser_report(rep, command: str, report: Path | None, confusion_out: Path | None) -> None:  # type: ignore[no-untyped-def]
    """The held-out report and the model's own confusion table (its ``command``: ``command --confusion-out``)."""
    from mapping.semantics.laser_training import laser_confusion

    if report is not None:
        report.write_text(rep.model_dump_json(indent=1) + "\n")
    if confusion_out is not None:
        table = laser_confusion(rep, f"{command} --confusion-out {confusion_out}")
        confusion_out.write_text(table.model_dump_json(indent=1, by_alias=True) + "\n")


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
        furniture: Annotated[bool, typer.Option("--furniture", help="also scan the same-building ipa maps with "
                                                "their *_furnitures.png drawn")] = False,
        augment: Annotated[bool, typer.Option("--augment", help="also a second set of scans with clutter discs, "
                                              "no-return runs and robot-like poses")] = False,
        real_registration: Annotated[Path | None, typer.Option(
            "--real-registration", help="registration results of Radish logs to their ipa plans "
            "(benchmarks/results/radish_registration.json): their real scans join the training set")] = None,
        real_logs: Annotated[str | None, typer.Option("--real-logs", help="comma-separated logs of that file "
                                                      "(default: all)")] = None,
        fov: Annotated[float, typer.Option("--fov", min=10.0, max=360.0, help="the laser's field of view (degrees; "
                                           "one beam per degree); 180 = the simulator's default laser")] = 180.0,
        confusion_out: Annotated[Path | None, typer.Option(
            "--confusion-out", help="write the model's own confusion table (held-out maps no varied-test-bed tour "
            "scores), the file shipped beside a model of another field of view")] = None,
        measure: Annotated[Path | None, typer.Option(
            "--measure", help="measure this trained model file on the held-out scans of the --fov laser instead "
            "of training one (--report / --confusion-out as after training; --out is not written)")] = None,
    ) -> None:
        """Train the laser scene classifier (generated floors + ipa training maps); test on held-out ipa maps."""
        from mapping.semantics.laser_data import ScanAugmentation
        from mapping.semantics.laser_real import read_registration
        from mapping.semantics.laser_training import measure_laser, train_laser
        from mapping.semantics.scene_classifier import load_classifier

        command = f"semmap train-laser --data {data} --scans {scans} --seed {seed}"
        if measure is not None:
            if furniture or augment or real_registration is not None or update_model is not None:
                typer.echo("--measure: measures a trained model; --furniture, --augment, --real-registration and "
                           "--update-model train one", err=True)
                raise typer.Exit(code=1)
            command += (f" --fov {fov:g}" if fov != 180.0 else "") + f" --measure {measure}"
            try:
                clf = load_classifier(measure)
                trained = clf.meta.get("laser", {}).get("fov_deg")
                if trained is not None and float(trained) != fov:
                    typer.echo(f"--measure: {measure} was trained on a {trained:g}° laser, --fov is {fov:g}", err=True)
                    raise typer.Exit(code=1)
                rep = measure_laser(clf, data, per_map=scans, seed=seed, fov_deg=None if fov == 180.0 else fov)
            except SemmapError as exc:
                typer.echo(str(exc), err=True)
                raise typer.Exit(code=1) from None
            _write_laser_report(rep, command, report, confusion_out)
            typer.echo(f"{measure} held-out: accuracy {rep.accuracy:.3f}, room vs hallway "
                       f"{rep.room_vs_hallway_accuracy:.3f} on {rep.test_scans} scans; on {', '.join(rep.table_maps)}: "
                       f"{rep.table_confusion_counts}")
            return
        command += " --furniture" * furniture + " --augment" * augment
        command += f" --fov {fov:g}" if fov != 180.0 else ""
        if real_logs and real_registration is None:
            typer.echo("--real-logs: needs --real-registration", err=True)
            raise typer.Exit(code=1)
        try:
            real = []
            if real_registration is not None:
                names = [n.strip() for n in real_logs.split(",") if n.strip()] if real_logs else None
                real = read_registration(real_registration, names)
                command += f" --real-registration {real_registration}"
                command += f" --real-logs {','.join(t.log for t in real)}" if real else ""
            clf, rep = train_laser(data, per_map=scans, seed=seed, furniture=furniture,
                                   augment=ScanAugmentation() if augment else None, real=real, command=command,
                                   fov_deg=None if fov == 180.0 else fov)
        except SemmapError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        clf.save(out)
        _write_laser_report(rep, clf.meta["command"], report, confusion_out)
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
        holdout_buildings: Annotated[str | None, typer.Option(
            "--holdout-buildings", help="comma-separated buildings held out instead (images named BUILDING__*, as "
            "`semmap camera-images` writes them); the whole building is the test set")] = None,
        seed: Annotated[int, typer.Option("--seed")] = 0,
        l2: Annotated[float, typer.Option("--l2", min=0.0, help="L2 penalty of the logistic regression")] = 0.3,
        report: Annotated[Path | None, typer.Option("--report", help="held-out report JSON")] = None,
        update_model: Annotated[Path | None, typer.Option("--update-model", help="write the held-out confusion "
                                                          "into this semantic model file")] = None,
    ) -> None:
        """Train the CRFH-like camera scene classifier on labelled image folders (docs/models/camera-classifier.md)."""
        from mapping.semantics.camera_data import building_of
        from mapping.semantics.crfh import camera_confusion, labelled_folder, split_holdout, train_camera

        try:
            pairs = labelled_folder(folder)
            if holdout_buildings:
                held = {b.strip() for b in holdout_buildings.split(",") if b.strip()}
                missing = sorted(held - {building_of(p) for p, _ in pairs})
                if missing:
                    raise SemmapError(f"--holdout-buildings: no images of {missing} in {folder}")
                train = [x for x in pairs if building_of(x[0]) not in held]
                test = [x for x in pairs if building_of(x[0]) in held]
            else:
                train, test = split_holdout(pairs, fraction=holdout, rng=np.random.default_rng(seed))
            if not train:
                raise SemmapError(f"{folder}: no training images left after the hold-out")
            clf = train_camera(folder, pairs=train, l2=l2)
            m = _base_model(update_model) if update_model is not None else None
            if m is not None and sorted(m.appearance_classes) != clf.classes:
                raise SemmapError(f"{folder}: classes {clf.classes} differ from the model's {m.appearance_classes}")
        except SemmapError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        command = f"semmap train-camera {folder}" + (f" --holdout-buildings {holdout_buildings}" if holdout_buildings else "")
        clf = clf.model_copy(update={"meta": {**clf.meta, "command": command, "trained_on": folder.name,
                                              "test_images": len(test)}})
        clf.save(out)
        msg = f"{len(train)} training images, classes {clf.classes} -> {out}"
        if test:
            counts = camera_confusion(clf, test)
            rows = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
            acc = float(np.trace(counts) / counts.sum())
            msg += f"; held-out ({len(test)} images) accuracy {acc:.3f}, confusion (rows true) {rows.round(3).tolist()}"
            if report is not None:
                per = {}
                for b in sorted({building_of(p) for p, _ in test}):
                    sub = [x for x in test if building_of(x[0]) == b]
                    c = camera_confusion(clf, sub)
                    per[b] = {"images": len(sub), "accuracy": round(float(np.trace(c) / c.sum()), 4)}
                report.write_text(json.dumps({
                    "command": command, "classes": clf.classes, "train_images": len(train), "test_images": len(test),
                    "accuracy": round(acc, 4), "confusion_counts": counts.astype(int).tolist(),
                    "confusion_rows": rows.round(4).tolist(), "per_building": per}, indent=1) + "\n")
            if m is not None:
                order = [clf.classes.index(c) for c in m.appearance_classes]
                table = _confusion_table(rows[np.ix_(order, order)].tolist(), list(m.appearance_classes))
                m = m.with_tables(confusion={"camera": table}, provenance={
                    "confusion.camera": f"held-out {len(test)} images ({command})"})
                update_model.write_text(m.to_json())  # type: ignore[union-attr]
        typer.echo(msg + "; use it with --camera-model or config semantics.camera_classifier")

    @app.command("camera-images")
    def camera_images_cmd(
        out: Annotated[Path, typer.Argument(help="folder to write OUT/<class>/<building>__<k>.png into")],
        floors: Annotated[str, typer.Option("--floors", help="comma-separated 'ipa:NAME' or 'generated:SEED'; "
                                            "'ipa' = all 20 ipa test maps")] = "ipa",
        per_building: Annotated[int, typer.Option("--per-building", min=1, help="frames per building")] = 150,
        seed: Annotated[int, typer.Option("--seed")] = 0,
        data: Annotated[Path | None, typer.Option("--data", help="shared data folder (default $SEMMAP_DATA or "
                                                  "../shared/data)")] = None,
    ) -> None:
        """Render labelled camera frames in simulated buildings (training data of `semmap train-camera`)."""
        from mapping.semantics.camera_data import write_camera_set
        from mapping.simulation.generated_floor import generated_floor
        from mapping.simulation.ipa_floor import IPA_MAPS, ipa_floor

        specs = [s.strip() for s in floors.split(",") if s.strip()]
        specs = [f"ipa:{n}" for n in IPA_MAPS] if specs == ["ipa"] else specs
        try:
            plans = []
            for spec in specs:
                if spec.startswith("ipa:"):
                    plans.append(ipa_floor(spec[4:], data_dir=data))
                elif spec.startswith("generated:"):
                    plans.append(generated_floor(seed=int(spec.split(":", 1)[1])))
                else:
                    raise SemmapError(f"--floors: {spec!r} is neither ipa:NAME nor generated:SEED")
            counts = write_camera_set(out, plans, per_building=per_building, seed=seed)
        except (SemmapError, ValueError, OSError) as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        total = sum(sum(c.values()) for c in counts.values())
        typer.echo(f"{total} frames of {len(counts)} buildings -> {out}")
