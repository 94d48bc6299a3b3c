"""Leave one building out for a hand-set constant on the varied test bed, from ``varied_tours`` results files.

    python -m benchmarks.mapping.varied_lobo --constant SECTION.FIELD --arm VALUE FILE[,FILE] [--arm ...]
        [--out PATH]

Each ``--arm`` is one value of the constant, with the ``benchmarks.mapping.varied_tours`` results file(s) that hold
the varied bed's tours mapped at that value (every other option alike; files are joined per (building, seed), so a
dense file and a third_visited file of one configuration make one arm). For every building B of the bed the value is
chosen on the OTHER buildings (every seed) by a rule fixed before the runs:

1. admissible: no tour of the fit buildings has a negative language gain with either narrator;
2. among those, the most Fig. 8 hits (dense narrator, the named label first, pooled over the fit tours);
3. ties: the higher mean dense accuracy over the fit tours; then the arm given first.

B's tours are then read at the chosen value: the held-out figures. Reported per building (the chosen value, its
dense accuracy, Fig. 8 hits of mapped referents, dense and third_visited gains) and over the bed (the mean of the
held-out tours, the pooled Fig. 8 count, per seed, the worst building and the tours with a negative gain). Nothing
is mapped here. Writes ``--out`` ``.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.provenance import read_results, write_results

NARRATORS = ("dense", "third_visited")


def load_arm(files: list[Path]) -> dict[tuple[str, int], dict]:  # type: ignore[type-arg]
    """(building, seed) → the tour's row, the fields of every file joined (later files add their narrators)."""
    out: dict[tuple[str, int], dict] = {}  # type: ignore[type-arg]
    for f in files:
        for row in read_results(f)["tours"]:
            out.setdefault((row["building"], int(row["seed"])), {}).update(
                {k: v for k, v in row.items() if v is not None})
    return out


def tour_figures(row: dict) -> dict[str, float]:  # type: ignore[type-arg]
    """The figures one tour contributes: dense accuracy (%), gains (points), Fig. 8 hits and mapped referents."""
    f8 = row.get("fig8_dense") or {}
    return {"dense": 100.0 * row["semantic_language_dense"], "gain_dense": row["language_gain_dense"],
            "gain_third_visited": row["language_gain_third_visited"],
            "fig8_hits": float(f8.get("named_first", 0)), "fig8_mapped": float(f8.get("mapped", 0))}


def choose(arms: list[tuple[str, dict]], tours: list[tuple[str, int]]) -> str:  # type: ignore[type-arg]
    """The rule of the module docstring on the fit tours ``tours``: the chosen arm's value."""
    best: tuple[float, float, int] | None = None
    pick = arms[0][0]
    for i, (value, rows) in enumerate(arms):
        figs = [tour_figures(rows[t]) for t in tours]
        if any(f["gain_dense"] < 0 or f["gain_third_visited"] < 0 for f in figs):
            continue
        key = (sum(f["fig8_hits"] for f in figs), float(np.mean([f["dense"] for f in figs])), -i)
        if best is None or key > best:
            best, pick = key, value
    return pick


def lobo(arms: list[tuple[str, dict]]) -> dict:  # type: ignore[type-arg]
    """Every building held out in turn: its chosen value and its tours' figures at that value."""
    common = sorted(set.intersection(*(set(rows) for _, rows in arms)))
    buildings = sorted({b for b, _ in common})
    by_value = dict(arms)
    per_building, held = {}, []
    for b in buildings:
        value = choose(arms, [t for t in common if t[0] != b])
        rows = [(t, tour_figures(by_value[value][t])) for t in common if t[0] == b]
        held += [(t, value, f) for t, f in rows]
        per_building[b] = {"value": value, **{k: float(np.mean([f[k] for _, f in rows])) for k in
                                              ("dense", "gain_dense", "gain_third_visited")},
                           "fig8_hits": int(sum(f["fig8_hits"] for _, f in rows)),
                           "fig8_mapped": int(sum(f["fig8_mapped"] for _, f in rows))}
    seeds = sorted({s for _, s in common})

    def pooled(sel: list) -> dict[str, float]:  # type: ignore[type-arg]
        hits, mapped = sum(f["fig8_hits"] for _, _, f in sel), sum(f["fig8_mapped"] for _, _, f in sel)
        return {"dense": float(np.mean([f["dense"] for _, _, f in sel])),
                "gain_dense": float(np.mean([f["gain_dense"] for _, _, f in sel])),
                "gain_third_visited": float(np.mean([f["gain_third_visited"] for _, _, f in sel])),
                "fig8_hits": int(hits), "fig8_mapped": int(mapped), "fig8": hits / mapped if mapped else float("nan")}

    worst = {k: min(per_building, key=lambda b: per_building[b][k]) for k in ("dense", "gain_third_visited")}
    return {"buildings": per_building, "tours": [{"building": t[0], "seed": t[1], "value": v, **f} for t, v, f in held],
            "held_out": pooled(held), "per_seed": {str(s): pooled([h for h in held if h[0][1] == s]) for s in seeds},
            "worst_building": {k: {"building": b, "value": per_building[b][k]} for k, b in worst.items()},
            "negative_tours": [f"{t[0]}/{t[1]} {n}" for t, _, f in held for n in NARRATORS if f[f"gain_{n}"] < 0],
            "in_sample": {v: pooled([(t, v, tour_figures(rows[t])) for t in common]) for v, rows in arms}}


def markdown(constant: str, res: dict) -> str:  # type: ignore[type-arg]
    lines = [f"# Leave one building out: `{constant}` on the varied test bed", "",
             "| held-out building | value chosen on the other five | dense accuracy % | Fig. 8 dense | gain dense | "
             "gain third_visited |", "|---|---|---|---|---|---|"]
    for b, r in res["buildings"].items():
        lines.append(f"| {b} | {r['value']} | {r['dense']:.1f} | {r['fig8_hits']}/{r['fig8_mapped']} | "
                     f"{r['gain_dense']:+.2f} | {r['gain_third_visited']:+.2f} |")
    h = res["held_out"]
    lines.append(f"| **held out, all** | | {h['dense']:.1f} | {h['fig8_hits']}/{h['fig8_mapped']} = "
                 f"{100 * h['fig8']:.1f} % | {h['gain_dense']:+.2f} | {h['gain_third_visited']:+.2f} |")
    for s, p in res["per_seed"].items():
        lines.append(f"| seed {s} | | {p['dense']:.1f} | {p['fig8_hits']}/{p['fig8_mapped']} | {p['gain_dense']:+.2f} | "
                     f"{p['gain_third_visited']:+.2f} |")
    lines += ["", "In sample (every building at one value): " + "; ".join(
        f"{v}: dense {p['dense']:.1f} %, Fig. 8 {p['fig8_hits']}/{p['fig8_mapped']}, gain dense {p['gain_dense']:+.2f}, "
        f"third_visited {p['gain_third_visited']:+.2f}" for v, p in res["in_sample"].items()) + ".", "",
        "Worst building: " + ", ".join(f"{k} {w['building']} ({w['value']:.2f})" for k, w in res["worst_building"].items())
        + f"; tours with a negative held-out gain: {', '.join(res['negative_tours']) or 'none'}."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--constant", required=True, help="SECTION.FIELD whose values the arms hold")
    ap.add_argument("--arm", nargs=2, action="append", required=True, metavar=("VALUE", "FILE[,FILE]"))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    arms = [(v, load_arm([Path(f) for f in files.split(",")])) for v, files in args.arm]
    res = {"constant": args.constant, "arms": {v: files for v, files in args.arm}, **lobo(arms)}
    write_results(args.out.with_suffix(".json"), res)
    text = markdown(args.constant, res)
    write_results(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
