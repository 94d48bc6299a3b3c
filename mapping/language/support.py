"""Whether the map supports an allocentric referent (issue 19 item 4; not in the paper; docs/language.md).

ICRA 2014 §IV-C.2 attaches a label factor ρ_f P(w | Λ) + (1 − ρ_f)/L to every referent candidate f, and
:func:`mapping.language.grounding.exclusive_correspondence` sets ρ_f from the relation's prior π and the *other*
candidates' label beliefs, never f's own (its own belief meets the factor in the region's graph, so nothing is
counted twice). When the referent is a room the robot never entered (most of what a sparse narrator says from a
hallway), the only geometric fits can be hallway splinters: the factor then lands on places whose own evidence
says they cannot be "an office", and lowers their category (`benchmarks/language/sparse_diagnostics.py`).

``LanguageConfig.contradicted_below`` (0 = off, the paper) drops such a candidate: one whose own label belief
speaks against the word (ℓ_f = P(hear w | Λ_f) below chance 1/L) and whose probability of being the referent
given every candidate's belief, its own included,

    P(referent = f | ·) = π_f ℓ_f / (Σ_g π_g ℓ_g + π_∅ / L),

is below the floor. This is a decision to attach nothing there (an abstention on that candidate), not a change of
the kept factors' strength, so the regions that keep a factor still see their own evidence once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def referent_posterior(prior: NDArray[np.float64], heard: NDArray[np.float64], n_labels: int) -> NDArray[np.float64]:
    """P(referent = f | every candidate's label belief, f's own included) for every candidate f: ``prior`` π (the
    relation's, 1 − Σπ = "none of them", word at chance 1/L), ``heard`` ℓ_g = P(hear the word | Λ_g)."""
    none = max(1.0 - float(prior.sum()), 0.0)
    return prior * heard / max(float(prior @ heard) + none / n_labels, 1e-300)


def contradicted(prior: NDArray[np.float64], heard: NDArray[np.float64], n_labels: int,
                 floor: float) -> NDArray[np.bool_]:
    """Candidates whose own belief speaks against the word (ℓ_f < 1/L) and whose :func:`referent_posterior` is
    below ``floor``: no label factor goes there (``floor`` 0: none)."""
    if floor <= 0.0:
        return np.zeros(len(prior), dtype=bool)
    return (heard * n_labels < 1.0) & (referent_posterior(prior, heard, n_labels) < floor)


def supported(prior: NDArray[np.float64], heard: NDArray[np.float64], n_labels: int,
              floor: float) -> NDArray[np.bool_]:
    """``LanguageConfig.posterior_support``: candidates whose :func:`referent_posterior` reaches ``floor`` (the
    clause's ``abstain_below``). Only they keep a label factor, and the clause abstains only when none does: a
    region whose own belief fits the word ("the elevator lobby" beside a region the classifier half calls a lobby)
    is singled out by the map even when the relation fits many regions alike, while the candidates the map cannot
    single out get nothing rather than ρ ≈ 0.8/n each. The kept factors keep their strength ρ_f (own belief
    excluded), so nothing is counted twice."""
    return referent_posterior(prior, heard, n_labels) >= floor
