"""Register the Radish corrected logs to the ipa plans of their buildings (rotation, translation, scale, mirror).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.radish_registration [--only freiburg-079]

For each pair of ``benchmarks/mapping/radish_common.py`` (``freiburg-079`` ↔ ``Freiburg79_scan``,
``freiburg-101`` ↔ ``Freiburg101_scan``): the scan endpoints of the SLAM-corrected log (returns under 30 m,
one per 5 cm cell) are registered to the plan's wall boundary by
:func:`mapping.evaluation.plan_registration.register_to_plan` (coarse FFT search over mirror × metres per
pixel 0.035–0.07 × heading, then similarity ICP). Reports the transform, the plan's fitted resolution and the
quality: median endpoint-to-wall distance and the share of endpoints within 0.1 / 0.15 / 0.3 m of a wall
(real rooms hold furniture, people and glass the plans do not draw, so the share is well below 1 on a right
registration: the overlays show it). Writes ``benchmarks/results/radish_registration.{json,md}`` and
``radish_registration_<log>.png`` (the plan in grey, the registered endpoints red, the robot path blue), which
``benchmarks.mapping.radish_segmentation`` reads.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict

import numpy as np
from PIL import Image

from benchmarks.mapping.radish_common import BUILDINGS, REGISTRATION_JSON, RESULTS, load_log, plan_occupied, require_data
from benchmarks.provenance import write_results
from mapping.evaluation.plan_registration import (
    PlanTransform,
    register_to_plan,
    registration_quality,
    scan_endpoints,
    wall_boundary,
)

#: The resolutions the issue quotes from an earlier registration (issue 19 notes), for comparison only.
ISSUE_RESOLUTION = {"Freiburg79_scan": 0.0593, "Freiburg101_scan": 0.0497}


def overlay(path, occupied: np.ndarray, endpoints: np.ndarray, poses: np.ndarray, tr: PlanTransform) -> None:  # type: ignore[no-untyped-def]
    h, w = occupied.shape
    rgb = np.where(occupied[..., None], 200, 255).astype(np.uint8).repeat(3, axis=2)

    def paint(xy: np.ndarray, colour: tuple[int, int, int]) -> None:
        uv = tr.points(xy) / tr.resolution
        c = np.floor(uv[:, 0]).astype(int)
        r = h - 1 - np.floor(uv[:, 1]).astype(int)
        ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        rgb[r[ok], c[ok]] = colour

    walls = wall_boundary(occupied)
    rgb[walls] = (0, 0, 0)
    paint(endpoints, (220, 0, 0))
    paint(poses[:, :2], (0, 0, 230))
    Image.fromarray(rgb).save(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help="comma-separated subset of " + ",".join(BUILDINGS))
    args = ap.parse_args()
    require_data()
    names = [n for n in BUILDINGS if not args.only or n in args.only.split(",")]
    rows = []
    for name in names:
        log = load_log(name)
        occ = plan_occupied(log.plan)
        t0 = time.perf_counter()
        pts = scan_endpoints(log.scans)
        reg = register_to_plan(pts, occ)
        dt = time.perf_counter() - t0
        tr = reg.transform
        quality = {f"{d:g}": asdict(registration_quality(pts, occ, tr, inlier_m=d)) for d in (0.1, 0.15, 0.3)}
        poses = np.array([p for _, p in log.scans])
        overlay(RESULTS / f"radish_registration_{name}.png", occ, pts, poses, tr)
        row = {
            "log": name, "plan": log.plan, "scans": len(log.scans), "endpoints": len(pts),
            "transform": asdict(tr), "theta_deg": round(float(np.degrees(tr.theta)), 3),
            "issue_resolution": ISSUE_RESOLUTION.get(log.plan), "quality": quality,
            "mirror_margin": round(reg.mirror_margin, 3), "seconds": round(dt, 1),
        }
        rows.append(row)
        print(row, flush=True)
    write_results(REGISTRATION_JSON, rows, indent=1)
    lines = [
        "# Radish corrected logs registered to their ipa plans", "",
        "Scan endpoints (returns < 30 m, one per 5 cm cell) against the plan's wall boundary pixels; transform = log "
        "metres → plan metres (x = (col + ½)·res, y = (H − row − ½)·res). Quality: distance of every endpoint to the "
        "nearest wall boundary pixel (plan metres).", "",
        "| log | plan | scans | endpoints | m/px (issue's) | rotation ° | translation m | mirrored | median endpoint–wall m "
        "| within 0.1 m | within 0.15 m | within 0.3 m | s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        t, q = r["transform"], r["quality"]
        lines.append(
            f"| {r['log']} | {r['plan']} | {r['scans']} | {r['endpoints']} | {t['resolution']:.4f} ({r['issue_resolution']}) "
            f"| {r['theta_deg']:.2f} | ({t['tx']:.2f}, {t['ty']:.2f}) | {t['mirrored']} | {q['0.15']['median_m']:.3f} "
            f"| {100 * q['0.1']['inlier_fraction']:.1f} % | {100 * q['0.15']['inlier_fraction']:.1f} % "
            f"| {100 * q['0.3']['inlier_fraction']:.1f} % | {r['seconds']} |"
        )
    lines += [
        "", "Overlays: " + ", ".join(f"`radish_registration_{r['log']}.png`" for r in rows) + " (plan grey, walls black, "
        "registered endpoints red, robot path blue). Endpoints off the walls are furniture, people, glass and what the "
        "laser sees through windows and open doors beyond the drawn building; the share within 0.15 m is therefore a "
        "floor, not the registration error.",
    ]
    write_results(REGISTRATION_JSON.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
