"""Named configuration profiles: documented sets of field overrides applied on top of :mod:`mapping.config`'s defaults.

The defaults reproduce the papers; a profile is a named departure from them (docs/config.md, "Profiles"):

- ``paper``: no overrides, the defaults.
- ``robust``: issue 18's options for real SLAM logs (laser odometry, pairwise consistency, verified place
  recognition, revisit weighting), all of them off by default.

A profile names fields by their ``SECTION.FIELD`` keys (those of ``--set SECTION.FIELD=VALUE``) and is validated by
:class:`~mapping.config.SemmapConfig` when it is built, so a profile naming a field that does not exist fails when
this module is imported. A run resolves, in order: the defaults, the profile, a config file, ``--set`` overrides
(:func:`resolve_config`), each later one winning. :func:`parse_set_items` is the one parser of ``--set`` items (the
command line's and the benchmarks').
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator

from mapping.config import SemmapConfig, read_config_file
from mapping.config_legacy import LEGACY_KEYS, upgrade_legacy_keys

#: The profile a run uses when it names none: the defaults.
DEFAULT_PROFILE = "paper"


class UnknownProfile(ValueError):
    """A profile name not in :data:`PROFILES`; the message names it and lists the valid ones."""


class ConfigProfile(BaseModel):
    """One named profile: ``{"SECTION.FIELD": value}`` overrides of the defaults, checked when it is built."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    summary: str
    overrides: dict[str, Any]

    @model_validator(mode="after")
    def _names_real_fields(self) -> ConfigProfile:
        for key in self.overrides:
            if key in LEGACY_KEYS:
                raise ValueError(f"{key}: an old key; a profile names {LEGACY_KEYS[key]}")
        SemmapConfig().with_overrides(self.overrides)  # unknown sections/fields and bad values raise here
        return self


#: Issue 18's options for real SLAM logs (docs/config.md, "Profiles"; each option in docs/semantic-graph.md).
_ROBUST: dict[str, Any] = {
    # Laser odometry: the odometry edge from scan-to-scan registration, with slip and reverse handling, a local
    # refinement at the finish, and the laser odometry exported as the map's trajectory.
    "nodes.scan_odometry": True,
    "nodes.scan_odometry_slip_deg": 1.5,
    "nodes.scan_odometry_reverse": True,
    "pose_graph.finish_local_radius": 5,
    "nodes.export_scan_odometry": True,
    # Pairwise consistency (PCM) of closures, with the odometry's own covariance.
    "closures.pcm_chi2": 16.3,
    "closures.odometry_sigma_scale": 1,
    # The log's odometry-to-laser delay, estimated from the log itself.
    "nodes.odometry_delay_auto": True,
    # Place recognition, each proposal verified by submaps (the chain-ambiguity test).
    "place_recognition.enabled": True,
    "place_recognition.submap_nodes": 20,
    "place_recognition.max_range": 15,
    "place_recognition.max_distance": 0.6,
    "place_recognition.submap_fitness": 0.5,
    "place_recognition.submap_tests": "chain_ambiguity",
    # Revisit weighting, the finish round's graph-wide test, spatial ambiguity, agreeing revisits.
    "weights.revisit_closures": True,
    "closures.finish_graph_chi2": 16.3,
    "closures.spatial_ambiguity_nodes": 30,
    "weights.revisit_agreeing_chi2": 16.3,
}

#: Every profile by name, ``paper`` first.
PROFILES: dict[str, ConfigProfile] = {
    p.name: p
    for p in (
        ConfigProfile(name="paper", summary="the defaults: the papers' algorithms and values", overrides={}),
        ConfigProfile(name="robust", summary="issue 18's options for real SLAM logs, on top of the defaults",
                      overrides=_ROBUST),
    )
}


def profile_names() -> list[str]:
    """The valid profile names, in :data:`PROFILES`' order."""
    return list(PROFILES)


def get_profile(name: str) -> ConfigProfile:
    """The profile ``name``; :class:`UnknownProfile` naming it and the valid names otherwise."""
    try:
        return PROFILES[name]
    except KeyError:
        raise UnknownProfile(f"{name!r} is not a profile (the profiles: {', '.join(PROFILES)})") from None


def parse_set_items(items: Sequence[str]) -> dict[str, Any]:
    """``SECTION.FIELD=VALUE`` items (``--set``; VALUE as JSON, else a string) as ``{"SECTION.FIELD": value}``;
    ``ValueError`` naming an item without ``=``. The keys are checked where they are applied."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{item}: expected SECTION.FIELD=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _current_keys(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` with old keys (``topology.closure_pcm_chi2``) at their new names, so a later layer's old key
    replaces an earlier layer's new one instead of being refused as given twice."""
    return {LEGACY_KEYS.get(key, key): value for key, value in overrides.items()}


def profile_overrides(name: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Profile ``name``'s ``{"SECTION.FIELD": value}`` overrides, then ``overrides`` (``--set``) over them."""
    return {**get_profile(name).overrides, **_current_keys(overrides or {})}


def resolve_config(profile: str = DEFAULT_PROFILE, *, path: str | Path | None = None,
                   overrides: Mapping[str, Any] | None = None) -> SemmapConfig:
    """The configuration of a run: the defaults, then profile ``profile``, then the config file at ``path`` (JSON or
    YAML, any subset of sections and fields), then ``overrides`` (``{"SECTION.FIELD": value}``, ``--set``)."""
    config = SemmapConfig().with_overrides(get_profile(profile).overrides)
    if path is not None:
        config = config.with_overrides(_dotted(read_config_file(path)))
    return config.with_overrides(overrides or {})


def _dotted(data: Mapping[str, Any]) -> dict[str, Any]:
    """A nested config dict (a config file's) as ``{"SECTION.FIELD": value}``, old keys moved."""
    out: dict[str, Any] = {}
    for section, fields in upgrade_legacy_keys(data).items():
        if not isinstance(fields, Mapping):
            raise ValueError(f"{section}: expected a section of fields")
        out |= {f"{section}.{name}": value for name, value in fields.items()}
    return out
