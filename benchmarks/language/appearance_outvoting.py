"""Issue 19 cause (d): a heard label on its room's region against that region's appearance factor, factor by factor.

    OMP_NUM_THREADS=1 python -m benchmarks.language.appearance_outvoting [--buildings office_g,office_c]
        [--seeds 0-2] [--set SECTION.FIELD=VALUE ...] --out PATH

Every tour is mapped as ``benchmarks.language.dense_cause_audit`` maps it (``dense_diagnostics.diagnose_tour``, the
dense narrator, nothing patched) and audited the same way; on the ML particle's semantic layer each true room's main
region (the region holding most of its nodes) is then read through ``FactorGraphSemantics.category_factors``: the log
messages into C_r whose sum is the region's belief (ICRA 2014 Fig. 4, §IV-C.1 and §IV-C.2; the paper numbers no
equation of the semantic layer, eq. (2) is its factor of the posterior). For the room's category c against c*, the
belief's most probable other category, the report gives each factor's log-odds log F(c) − log F(c*): the label
message Λ_r → C_r (§IV-C.2, ρ P(w | Λ) + (1 − ρ)/L through ψ), the appearance factor as the layer uses it (tempered
by CORR, clipped by the labelled bound) and as Fig. 4 has it (``appearance_paper``: every node's classifier outputs an
independent look, nothing clipped), the prior and the extent cue; N and N_eff, the region's looks and what the
correlation options count them as; and ``table``, log P(A | c) − log P(A | c*) of the appearance class A most of the
region's nodes read (what the appearance factor tends to when A_r is pinned, whatever the number of looks).
``paper`` is the sum with Fig. 4's appearance factor: > 0 means the paper's own model lets the label win.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import int_ranges, overrides_needing_out
from benchmarks.language.dense_cause_audit import audit_row
from benchmarks.language.dense_diagnostics import diagnose_tour
from benchmarks.provenance import write_results

#: The factors of ``category_factors``, in the report's order.
FACTORS = ("label", "appearance", "appearance_paper", "prior", "extent")


def room_factors(sem: Any, region_of: Mapping[int, int], room_of: Mapping[int, str],
                 category_of: Mapping[str, str]) -> list[dict[str, Any]]:
    """Per true room, its main region's factors into C_r as log-odds of its category against the belief's most
    probable other category (module docstring). Rooms whose region holds place labels or borrows are left out."""
    members: dict[int, list[int]] = defaultdict(list)
    for n, r in region_of.items():
        members[r].append(n)
    cats = list(sem.categories)
    classes = list(sem.appearance_classes)
    table = np.log(np.maximum(sem.model.appearance_table, 1e-300))
    out = []
    for g in sorted(set(room_of.values())):
        c = category_of[g]
        regs = Counter(region_of[n] for n in room_of if room_of[n] == g)
        r, k = regs.most_common(1)[0]
        f = sem.category_factors(r)
        if f is None:
            continue
        belief = sem.category_distribution(r)
        i = cats.index(c)
        rival = max((j for j in range(len(cats)) if j != i), key=lambda j: belief[j])
        looks = Counter(classes[int(np.argmax(sem.node_evidence(n)))] for n in members[r]
                        if np.ptp(sem.node_evidence(n)) > 0)
        odds = {name: float(f[name][i] - f[name][rival]) for name in FACTORS}
        top = looks.most_common(1)[0][0] if looks else None
        out.append({"room": g, "category": c, "region": r, "room_nodes": k, "region_nodes": len(members[r]),
                    "belief": float(belief[i]), "top": cats[int(np.argmax(belief))], "rival": cats[rival],
                    "looks": dict(looks), "N": sum(looks.values()), "N_eff": sem.appearance_looks(r),
                    "heard": sem.heard_category_mass(members[r]), "odds": odds,
                    "table": None if top is None else float(table[i, classes.index(top)] - table[rival, classes.index(top)]),
                    "paper": odds["label"] + odds["appearance_paper"] + odds["prior"] + odds["extent"],
                    "used": odds["label"] + odds["appearance"] + odds["prior"] + odds["extent"]})
    return out


def report(tours: list[dict[str, Any]]) -> str:
    lines = ["# Cause (d): the heard label's factor against the appearance factor, per room's main region", "",
             "Log-odds (natural log) of the room's category c against c*, the belief's most probable other category, "
             "per factor into C_r (`FactorGraphSemantics.category_factors`). used = the sum the layer uses (its belief), "
             "paper = with Fig. 4's appearance factor (independent looks, no clipping); > 0: c wins. table = log P(A | c) "
             "− log P(A | c*) of the class most of the region's nodes read. heard: Σ ρ of the label factors on the region "
             "by category. Rooms listed: (d) loss ≥ 0.5 points, or a label of c on the region.", "",
             "| tour | room | c | acc. % | (d) pts | region (room's / all nodes) | belief c / top | c* | label | "
             "appearance used | appearance paper | table | N / N_eff | looks | used | paper | heard |",
             "|" + "---|" * 17]
    for t in tours:
        audit = {r["room"]: r for r in t["audit"]["rooms_detail"]}
        for x in t["rooms"]:
            a = audit[x["room"]]
            own = x["heard"].get(x["category"], 0.0)
            if a["classes"]["d"] < 0.005 and own <= 0.0:
                continue
            o = x["odds"]
            tb = "–" if x["table"] is None else f"{x['table']:+.2f}"
            lines.append(
                f"| {t['building']}/{t['seed']} | {x['room']} | {x['category']} | {100 * a['accuracy']:.0f} | "
                f"{100 * a['classes']['d']:.1f} | R{x['region']} ({x['room_nodes']}/{x['region_nodes']}) | "
                f"{x['belief']:.2f} / {x['top']} | {x['rival']} | {o['label']:+.2f} | {o['appearance']:+.2f} | "
                f"{o['appearance_paper']:+.2f} | {tb} | {x['N']} / {x['N_eff']:.1f} | "
                + ", ".join(f"{k} {v}" for k, v in sorted(x["looks"].items())) + f" | {x['used']:+.2f} | {x['paper']:+.2f} | "
                + ", ".join(f"{k} {v:.2f}" for k, v in sorted(x["heard"].items(), key=lambda kv: -kv[1])) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--buildings", default="office_g,office_c")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    tours = []
    for b in args.buildings.split(","):
        for s in int_ranges(args.seeds):
            row = diagnose_tour(b, s, narrator="dense", particles=args.particles, overrides=overrides,
                                layer_view=room_factors)
            tours.append({"building": b, "seed": s, "semantic_accuracy": row["semantic_accuracy"],
                          "rooms": row.pop("layer_view"), "audit": audit_row(row),
                          "causes": {r["room"]: {"loss": r["loss"], "named": r["named"],
                                                 "utterances": len(r["utterances"]),
                                                 "attached": sum(bool(u["factors"]) for u in r["utterances"])}
                                     for r in row["rooms_detail"]}})
            print(f"{b}/{s}: sem {100 * row['semantic_accuracy']:.1f} %", flush=True)
            write_results(args.out.with_suffix(".json"), {"overrides": overrides, "tours": tours}, sys.argv)
    text = report(tours)
    write_results(args.out.with_suffix(".md"), text, sys.argv)
    print(text)


if __name__ == "__main__":
    main()
