"""The one place for semmap's parameters; the defaults reproduce the papers.

Sections follow the pipeline (kiss-icp style). Values the papers give carry their equation
number; values the papers leave open say so and give the reason for the choice. Load a YAML
or JSON override with :func:`load_config`; environment variables ``SEMMAP_<SECTION>__<FIELD>``
are not read here (the server has its own settings) so a run is reproducible from its file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class NodeConfig(_Section):
    """Topology nodes (ICRA 2014 §IV-A): one node at the first scan after every ``spacing`` metres."""

    spacing: float = Field(1.0, gt=0.0, description="metres of travel between nodes (paper: 1 m)")


class ParticleConfig(_Section):
    """Rao-Blackwellized particle filter (eq. 3-4, §IV-D)."""

    count: int = Field(10, ge=1, description="particles (paper: 10)")
    seed: int = 0
    resample_ess_fraction: float = Field(0.5, gt=0.0, le=1.0, description="resample when ESS < fraction·N")


class SimulationConfig(_Section):
    """The guided-tour simulator. Classifier error rates and narration frequency are parameters
    so results can be reported against them."""

    beams: int = Field(181, ge=2, description="laser beams over the field of view")
    fov_deg: float = Field(180.0, gt=0.0, le=360.0)
    range_max: float = Field(30.0, gt=0.0, description="metres")
    range_min: float = Field(0.05, ge=0.0)
    range_noise_std: float = Field(0.01, ge=0.0, description="metres, Gaussian")
    dropout_rate: float = Field(0.01, ge=0.0, le=1.0, description="fraction of beams with no return")
    scan_rate_hz: float = Field(5.0, gt=0.0)
    odom_rate_hz: float = Field(10.0, gt=0.0)
    speed: float = Field(0.8, gt=0.0, description="m/s along the planned path")
    # Odometry drift: per metre travelled and per radian turned, std of multiplicative noise.
    odom_trans_noise: float = Field(0.02, ge=0.0, description="std of translation error per metre")
    odom_rot_noise: float = Field(0.02, ge=0.0, description="std of heading error per radian turned")
    odom_drift_per_m: float = Field(0.002, ge=0.0, description="std of heading drift (rad) per metre")
    laser_classifier_accuracy: float = Field(0.8, ge=0.0, le=1.0, description="P(simulated laser class correct)")
    camera_classifier_accuracy: float = Field(0.7, ge=0.0, le=1.0, description="P(simulated camera class correct)")
    appearance_rate_hz: float = Field(1.0, ge=0.0, description="appearance events per second per source")
    narration_per_room: float = Field(0.8, ge=0.0, le=1.0, description="P(the guide names a visited room)")
    allocentric_fraction: float = Field(0.4, ge=0.0, le=1.0, description="share of utterances that are allocentric")
    revisit_fraction: float = Field(0.3, ge=0.0, le=1.0, description="share of rooms the tour visits twice")
    images: bool = Field(False, description="render camera frames into images/")


class EvaluationConfig(_Section):
    """The metrics of ICRA 2014 §V and of Kümmerle et al. 2009 (``docs/metrics.md``)."""

    close_pair_distance: float = Field(
        1.0, gt=0.0, description="metres; node pairs strictly closer than this in TRUE poses are 'close' (§V-A, eq. 13)"
    )
    # The paper does not say whether consecutive nodes count; they are close pairs like any other.
    include_consecutive_pairs: bool = Field(True, description="count consecutive nodes as close pairs")
    max_hops: int = Field(1, ge=0, description="close pairs more region hops apart than this are errors (§V-A)")
    truth_time_tolerance: float = Field(
        0.5, gt=0.0, description="s; a node whose t has no truth record this close is an error, not a guess"
    )
    timestamp_tolerance: float = Field(1e-4, gt=0.0, description="s; a trajectory stamp this close is an exact match")
    interpolation_gap: float = Field(
        0.5, gt=0.0, description="s; interpolate in SE(2) only between stamps at most this far apart"
    )
    rpe_delta: float = Field(1.0, gt=0.0, description="RPE step: metres of true travel (or seconds)")
    rpe_unit: Literal["m", "s"] = Field("m", description="unit of rpe_delta")


class SemmapConfig(_Section):
    """All sections together: what ``semmap map`` and a server session run with."""

    nodes: NodeConfig = NodeConfig()
    particles: ParticleConfig = ParticleConfig()
    simulation: SimulationConfig = SimulationConfig()
    evaluation: EvaluationConfig = EvaluationConfig()


def load_config(path: str | Path | None = None, **overrides: Any) -> SemmapConfig:
    """Defaults, then a JSON/YAML file, then keyword overrides of whole sections."""
    data: dict[str, Any] = {}
    if path is not None:
        p = Path(path)
        text = p.read_text()
        if p.suffix in {".yaml", ".yml"}:
            import yaml  # optional: only needed for YAML files

            data = yaml.safe_load(text) or {}
        else:
            data = json.loads(text)
    data.update(overrides)
    return SemmapConfig.model_validate(data)
