"""``/api/sessions/{id}/...`` reads over all particles (issue 20): the distinct hypotheses, the robot's region as a
distribution, a region's provenance (the factors behind its semantics, with their effects), and typed questions ("where is the kitchen?") answered with probabilities. ``/where`` is in
:mod:`server.routes.session_views`, answered the same way.

Questions are reads: nothing is stored, the map does not change.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query

from mapping.language.questions import parse_question
from server.belief_views import hypotheses_view, provenance_view, region_sentence, region_view
from server.deps import Authorized, LiveSessionDep, SettingsDep, StoreDep
from server.models import HypothesesAnswer, QuestionAnswer, QuestionIn, RegionDistribution, RegionProvenance
from server.routes.session_views import provenance_input, where_answer
from server.routes.sessions import read_fresh

router = APIRouter(prefix="/api/sessions", tags=["uncertainty"], dependencies=[Authorized])
MAX_HYPOTHESES = 50


@router.get("/{session_id}/hypotheses", response_model=HypothesesAnswer)
async def get_hypotheses(
    live: LiveSessionDep, store: StoreDep, settings: SettingsDep,
    k: Annotated[int, Query(ge=1, le=MAX_HYPOTHESES, description="how many distinct maps")] = 5,
) -> HypothesesAnswer:
    """The k most probable distinct maps: particles with the same topology pooled (mapping.uncertainty), each a
    semantic-map document with its probability and its diff against the most probable one."""
    doc = await read_fresh(live, settings, hypotheses_view, k, lambda: provenance_input(live, store), share=f"hypotheses:{k}")
    if doc is None:
        raise HTTPException(409, f"session_id: session {live.row.id!r} has no nodes yet (post scans with odometry)")
    return HypothesesAnswer.model_validate(doc)


@router.get("/{session_id}/regions/{region}/provenance", response_model=RegionProvenance)
async def get_region_provenance(live: LiveSessionDep, settings: SettingsDep, region: int) -> RegionProvenance:
    """The factors that moved region ``region`` (of the ML particle)'s category and label posterior: classifier
    outputs and utterances, each with the exact change its removal makes (mapping.provenance)."""
    doc = await read_fresh(live, settings, provenance_view, region)
    if doc is None:
        raise HTTPException(409, f"session_id: session {live.row.id!r} has no nodes yet (post scans with odometry)")
    if "missing" in doc:
        raise HTTPException(404, doc["missing"])
    return RegionProvenance.model_validate(doc)


async def region_distribution(live: LiveSessionDep, settings: SettingsDep) -> RegionDistribution:
    dist = await read_fresh(live, settings, region_view)
    if dist is None:
        raise HTTPException(409, f"session_id: session {live.row.id!r} has no nodes yet")
    return RegionDistribution(**dist, answer=region_sentence(dist, live.row.particles))


@router.get("/{session_id}/region/distribution", response_model=RegionDistribution)
async def get_region_distribution(live: LiveSessionDep, settings: SettingsDep) -> RegionDistribution:
    """Which region am I in, over all particles: the newest node's region, one entry per distinct node set."""
    return await region_distribution(live, settings)


@router.post("/{session_id}/questions", response_model=QuestionAnswer)
async def ask(live: LiveSessionDep, settings: SettingsDep, body: QuestionIn) -> QuestionAnswer:
    """A typed question answered from all particles: "where is the kitchen?" or "which region am I in?"."""
    q = parse_question(body.text)
    if q is None:
        raise HTTPException(422, "text: not a question the map answers (ask \"where is the kitchen?\" or "
                                 "\"which region am I in?\")")  # fmt: skip
    if q.kind == "which_region":
        region = await region_distribution(live, settings)
        return QuestionAnswer(text=body.text, kind=q.kind, label=None, answer=region.answer, region=region)
    assert q.label is not None
    where = await where_answer(live, settings, q.label)
    if where is None:  # an unknown word is a fair question: nothing is known about it
        sentence = f'No evidence for "{q.label}": it is not a label this map knows.'
        return QuestionAnswer(text=body.text, kind=q.kind, label=q.label, answer=sentence)
    return QuestionAnswer(text=body.text, kind=q.kind, label=q.label, answer=where.answer, where=where)
