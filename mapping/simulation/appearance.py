"""Simulated laser and camera scene classifiers (the appearance observations l_n, i_n of ICRA 2014 §IV-C.1).

The paper's classifiers (Mozos-style laser features, CRFH on images) output a distribution over the
appearance classes; here the output keeps the room's true class with the configured accuracy, else
names another class uniformly, and spreads probability the way a calibrated-but-unsure classifier would.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mapping.simulation.floor_plan import APPEARANCE_CLASSES

#: The predicted class's probability is drawn from U(P_TOP): always the arg-max, never certain.
P_TOP = (0.5, 0.95)


def classifier_output(
    true_class: str,
    *,
    accuracy: float,
    rng: np.random.Generator,
    classes: Sequence[str] = APPEARANCE_CLASSES,
) -> dict[str, float]:
    """Class → probability; the arg-max is ``true_class`` with probability ``accuracy``.

    The arg-max class gets ``p ~ U(0.5, 0.95)``; the other classes split ``1 − p`` by a flat
    Dirichlet. Rounded to 4 decimals (deterministic bytes; sums to 1 within 1e-4).
    """
    others = [c for c in classes if c != true_class]
    if rng.random() < accuracy or not others:
        top = true_class
    else:
        top = others[int(rng.integers(len(others)))]
    p_top = float(rng.uniform(*P_TOP))
    rest = [c for c in classes if c != top]
    split = rng.dirichlet(np.ones(len(rest))) * (1.0 - p_top) if rest else np.zeros(0)
    probs = {top: p_top, **{c: float(v) for c, v in zip(rest, split)}}
    return {c: round(probs[c], 4) for c in classes}
