"""The one place for semmap's parameters; the defaults reproduce the papers.

Sections follow Algorithm 1 of the ICRA 2014 paper, one per step, in the order it runs
(:class:`SemmapConfig`; docs/config.md). Values the papers give carry their equation number;
values the papers leave open say so and give the reason for the choice. Keys of the layout
before the regrouping are still accepted (:mod:`mapping.config_legacy`). Load a YAML
or JSON override with :func:`load_config`; named profiles of overrides (``paper``, ``robust``) are in
:mod:`mapping.config_profiles`, this module's companion; environment variables ``SEMMAP_<SECTION>__<FIELD>``
are not read here (the server has its own settings) so a run is reproducible from its file.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from mapping.config_legacy import upgrade_legacy_keys


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class NodeConfig(_Section):
    """Algorithm 1 step 1, the proposal's new node (ICRA 2014 §IV-A): one node at the first scan after every
    ``spacing`` metres, joined to the previous node by its odometry edge (G_t^-)."""

    spacing: float = Field(1.0, gt=0.0, description="metres of travel between nodes (paper: 1 m)")
    register_consecutive: bool = Field(
        True, description="refine each odometry edge by scan matching the two nodes' scans (paper: odometry only)"
    )
    register_recovery: Literal["off", "correlative"] = Field(
        "off", description="when ICP from the odometry guess fails or lands beyond the consecutive bounds: "
        "correlative: a correlative search around the guess over the recovery window, then ICP, kept when it "
        "converges (wheel slip: FR079's odometry is metres off at some nodes); off: the odometry edge"
    )
    recovery_window_xy: float = Field(2.5, gt=0.0, description="metres, half-width of the recovery search")
    recovery_window_theta_deg: float = Field(30.0, gt=0.0, description="degrees, half-width of the recovery search")
    register_min_fitness: float | None = Field(
        None, ge=0.0, le=1.0, description="inlier fraction a consecutive match needs (None: scan_match.min_fitness, "
        "the loop-closure verdict; a consecutive match starts from odometry and is bounded near it)"
    )
    register_degenerate: bool = Field(
        False, description="keep a degenerate consecutive match (a corridor): its pose and information fused with "
        "the motion model's, so the unobservable axis follows odometry and the rest the scans"
    )
    register_odometry_chi2: float | None = Field(
        None, gt=0.0, description="χ² bound (3 dof) on a consecutive match accepted only by a relaxed verdict "
        "(register_min_fitness, register_degenerate) or found by register_recovery: its pose must agree with the "
        "odometry guess under the motion model's sigmas, the heading sigma times register_odometry_heading_scale, "
        "else the edge is the odometry (None: no check)"
    )
    register_odometry_heading_scale: float = Field(
        3.0, gt=0.0, description="factor on the motion model's heading sigma in the register_odometry_chi2 check "
        "(real odometry's heading is several degrees off after a turn: Intel's right relaxed matches are up to 26° "
        "from it, while the wrong ones on fr-clinic slide in translation)"
    )
    register_triangle_deg: float | None = Field(
        None, gt=0.0, description="degrees: a consecutive match accepted only by a relaxed verdict or found by "
        "register_recovery is matched again from node k-2 (ICP from the two edges composed, the same relaxed "
        "verdict); unless that converges within this in heading and register_triangle_m in translation of the "
        "composition, the edge is the odometry (None: no check)"
    )
    register_triangle_m: float = Field(0.2, gt=0.0, description="metres, the translation bound of register_triangle_deg")
    register_submap_nodes: int | None = Field(
        None, ge=2, description="match a node's scan to a local submap of the last this many nodes' scans (the "
        "previous node's and its predecessors', put in its frame by the chain's registered edges, voxel-thinned) "
        "instead of the previous node's scan alone, as Cartographer's local SLAM does (None: the one scan)"
    )
    scan_odometry: bool = Field(
        False, description="laser odometry: the edge guess from every scan between the two nodes, each registered by "
        "ICP to a rolling cloud of the last scan_odometry_window scans from its wheel increment (the increment where "
        "that fails), not the wheel odometry alone; the node-to-node match refines it (paper: odometry edges)"
    )
    scan_odometry_step_m: float = Field(
        0.2, ge=0.0, description="metres: scan_odometry registers a scan once the wheels moved this far (or turned "
        "scan_odometry_step_deg) since the last registered one; a node's scan always"
    )
    scan_odometry_step_deg: float = Field(5.0, ge=0.0, description="degrees, the turn of scan_odometry_step_m")
    scan_odometry_window: int = Field(3, ge=1, description="registered scans in scan_odometry's rolling cloud")
    scan_odometry_max_shift_m: float = Field(
        0.25, gt=0.0, description="metres: a scan's scan_odometry match farther than this from its wheel increment "
        "is refused (the increment kept)"
    )
    scan_odometry_max_turn_deg: float = Field(
        8.0, gt=0.0, description="degrees: a scan's scan_odometry match turned farther than this from its wheel "
        "increment is refused (the increment kept)"
    )
    scan_odometry_min_fitness: float = Field(
        0.9, ge=0.0, le=1.0, description="inlier fraction a scan_odometry match needs (two scans centimetres apart "
        "overlap almost wholly: Intel's median is 0.96, fr-clinic's sparse long-range scans' 0.78, where the wheels "
        "are better than the matches)"
    )
    register_learned_noise: Literal["off", "relaxed", "all"] = Field(
        "off", description="the register_odometry_chi2 check uses the log's odometry noise learned online from the "
        "consecutive matches that passed the strict verdict (mapping/filter/odometry_noise.py: their residuals "
        "from the odometry guess over the motion model's sigmas, robust scale per axis) instead of the motion "
        "model's sigmas times register_odometry_heading_scale, once register_learned_noise_min strict matches are "
        "in; relaxed: on the relaxed and recovered matches, as the configured check; all: on the strict matches "
        "too; off: the configured check"
    )
    register_learned_noise_min: int = Field(
        20, ge=1, description="strict consecutive matches before register_learned_noise's sigmas replace the "
        "motion model's"
    )
    scan_odometry_points: int = Field(
        120, ge=3, description="points of each scan scan_odometry registers to its rolling cloud (evenly spaced)"
    )
    scan_odometry_voxel_m: float = Field(
        0.0, ge=0.0, description="metres: scan_odometry's rolling cloud keeps one point (the mean) per square cell "
        "of this side, a smaller cloud to build and search; 0: every point"
    )
    scan_odometry_tolerance: float | None = Field(
        None, gt=0.0, description="metres and radians: scan_odometry's ICP stops once a step is smaller than this "
        "(fewer iterations); None: scan_match.translation_tolerance and rotation_tolerance"
    )
    scan_odometry_reverse: bool = Field(
        False, description="scan_odometry: a scan whose match from the wheel increment is refused is matched again "
        "from the increment driven backwards (translation negated, rotation kept), kept when converged, well "
        "conditioned, within the bounds of the reversed increment, at scan_odometry_reverse_min_fitness and "
        "fitting at least as well as the forward match (mapping/filter/reversed_odometry.py; FR079's wheels "
        "report backing up as driving forward at a few nodes)"
    )
    scan_odometry_reverse_min_fitness: float = Field(
        0.7, ge=0.0, le=1.0, description="inlier fraction a scan_odometry_reverse match needs (it must also fit at "
        "least as well as the match from the forward increment)"
    )
    scan_odometry_slip_deg: float | None = Field(
        None, gt=0.0, description="degrees: a scan_odometry match refused for its inlier fraction alone (converged, "
        "within the bounds, at least scan_odometry_slip_min_fitness) whose rotation differs from the wheel "
        "increment's by more than this keeps its rotation, the wheels giving the translation: over one step that "
        "much turn is a wheel slip, not the match's heading noise (ACES; mapping/filter/wheel_slip.py); None: off, "
        "such a match gives way to the wheel increment whole"
    )
    scan_odometry_slip_min_fitness: float = Field(
        0.8, ge=0.0, le=1.0, description="inlier fraction a match needs for scan_odometry_slip_deg's heading "
        "(fr-clinic's partial matches, median 0.78, stay below it: at 0.7 their heading noise passes for slips)"
    )
    export_scan_odometry: bool = Field(
        False, description="scan_odometry: the exported trajectory registers each scan between two nodes to its "
        "node's scan from its laser-odometry pose relative to the node (the last tracked scan plus the wheel "
        "increment for a scan the motion filter skips), not from the wheels, and keeps that pose where the "
        "registration fails; the filter is unchanged (mapping/filter/node_store.py)"
    )
    scan_odometry_reverse_stop_m: float | None = Field(
        None, gt=0.0, description="metres; scan_odometry_reverse: a reversed match is kept only within "
        "scan_odometry_reverse_stop_scans scans of a wheel step (from one scan to the next) shorter than this, or of "
        "the last reversed match kept: a robot whose wheels read a reversal as forward still stops before it backs, "
        "and one cruising at a steady speed is not backing (fr-clinic's corridor, where ICP slides back from either "
        "start; mapping/filter/reverse_onset.py); None: off, any scan may reverse"
    )
    scan_odometry_reverse_stop_scans: int = Field(
        10, ge=1, description="scans after a wheel stop (or a kept reversal) within which "
        "scan_odometry_reverse_stop_m lets a reversed match be kept"
    )
    scan_odometry_slip_oscillating: bool = Field(
        False, description="scan_odometry_slip_deg: a scan_odometry match refused only for running out of ICP "
        "iterations (scan_match.max_iterations; at least scan_odometry_slip_min_fitness inliers, RMSE within "
        "scan_match.max_rmse, within the bounds) is a slip candidate too: its nearest neighbours cycle over a few "
        "poses at the minimum (MIT CSAIL; mapping/filter/refused_slip.py)"
    )
    scan_odometry_slip_max_turn_deg: float | None = Field(
        None, gt=0.0, description="degrees; scan_odometry_slip_deg: a converged scan_odometry match turned beyond "
        "scan_odometry_max_turn_deg but within this (within scan_odometry_max_shift_m, at least "
        "scan_odometry_slip_min_fitness inliers) keeps its rotation, the wheels giving the translation, when the "
        "wheels moved at least scan_odometry_slip_min_step_m since the last registered scan: MIT CSAIL's wheels "
        "turn 8-20 deg wrong within one step while driving (mapping/filter/refused_slip.py); None: off"
    )
    scan_odometry_slip_min_step_m: float = Field(
        0.1, ge=0.0, description="metres of wheel travel since the last registered scan that scan_odometry_slip_max_turn_deg "
        "needs (turning on the spot Intel's matches beyond the turn bound are wrong)"
    )
    odometry_delay_s: float = Field(
        0.0, description="seconds: each scan's odometry pose is interpolated at its stamp minus this, for a laser "
        "stamped late against its odometry (MIT CSAIL's FLASER poses fit its relations best about 0.1 s early: "
        "the wheels' heading per relation 2.9 -> 2.0 deg; Intel's at 0); 0: at the stamp (mapping/odometry.py)"
    )
    odometry_delay_auto: bool = Field(
        False, description="map_path estimates the log's delay from the log alone before mapping "
        "(mapping/odometry_delay.py: the laser odometry's full matches against the wheels' heading change) and "
        "maps with it as odometry_delay_s; needs the whole log first, so a mapper fed events directly refuses it"
    )
    register_consecutive_on_refusal: bool = Field(
        False, description="with scan_odometry and register_consecutive: the node-to-node match refines a node edge "
        "only when the laser odometry refused a scan's match outright (unconverged or beyond its bounds, the wheel "
        "increment kept) since the previous node; elsewhere the edge is the laser odometry's own, with the motion "
        "model's sigmas (as register_consecutive=false): single-scan node matches can lean the chain's heading one way "
        "edge after edge, while they repair the wheel steps the laser odometry refused (mapping/filter/node_store.py; "
        "measured in benchmarks/results/notes/issue18-loops.md)"
    )
    register_on_refusal_match_sigmas: bool = Field(
        False, description="with register_consecutive_on_refusal: an edge the gate leaves to the laser odometry keeps "
        "the laser odometry's pose but takes the sigmas of the node-to-node match of its two scans (the match's "
        "information plus the floors) when that match converges strictly, not the motion model's: the laser "
        "odometry's edge is registered at least as well, and the motion model's sigmas on most edges let closures "
        "bend the pose graph's chain (mapping/filter/node_store.py)"
    )
    register_on_refusal_sigma_gap: bool = Field(
        False, description="with register_on_refusal_match_sigmas: each of those sigmas (x, y, theta) plus the gap "
        "between the node match's pose and the laser odometry's on that axis, so an edge where the two disagree "
        "keeps an uncertainty of their disagreement (mapping/filter/node_store.py)"
    )


class ParticleConfig(_Section):
    """Algorithm 1's particles: the Rao-Blackwellized particle filter (eq. 3-4, §IV-D), normalised and resampled
    after each node."""

    count: int = Field(10, ge=1, description="particles (paper: 10)")
    seed: int = 0
    resample_ess_fraction: float = Field(0.5, gt=0.0, le=1.0, description="resample when ESS < fraction·N")
    share_pose_graphs: bool = Field(
        True, description="copies made by resampling share their parent's iSAM2 graph until one of them adds a "
        "constraint of its own (copy on write); the same maps as independent copies, each shared step solved once"
    )
    ml_ties_shared_map: bool = Field(
        False, description="beyond the paper: at the end of the tour, after the finish rounds, the particles tied for "
        "the highest cumulative log-weight (copies of one lineage whose finish rounds drew differently) that hold "
        "another map than the one most of them hold become copies of it, so the exported particle (the lowest id "
        "of the tied) holds the map with the most weight (mapping/filter/ml_ties.py); False = off"
    )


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
    images: bool = Field(False, description="render camera frames (image events, images/ of the tour folder; "
                         "mapping/simulation/camera.py)")
    image_rate_hz: float = Field(1.0, gt=0.0, description="camera frames per second when images is on")
    # Tour planning and driving (simulator extension; the paper drove a wheelchair by joystick).
    tour_rooms: int = Field(8, ge=1, description="rooms (non-hallway) the tour visits; `semmap simulate --rooms`")
    max_tour_length: float = Field(400.0, gt=0.0, description="metres; visits are dropped from the end beyond it")
    min_clearance: float = Field(0.3, ge=0.0, description="metres the planned path keeps from walls")
    plan_resolution: float = Field(0.1, gt=0.0, description="metres per cell of the planning grid")
    turn_rate: float = Field(0.8, gt=0.0, description="rad/s, maximum turn rate (turns in place at room centres)")
    dwell_s: float = Field(3.0, ge=0.0, description="seconds the guide pauses at each visited room")
    # Systematic odometry error (miscalibrated wheels; issue 19 test bed): applied to every step, no random draw.
    odom_scale_bias: float = Field(0.0, gt=-1.0, description="relative error of odometry translation: "
                                   "(1 + bias) x the true travel of every step")
    odom_turn_bias: float = Field(0.0, gt=-1.0, description="relative error of odometry rotation: "
                                  "(1 + bias) x the true turn of every step")
    odom_curvature_bias: float = Field(0.0, description="rad of heading the odometry adds per metre travelled "
                                       "(unequal wheel radii: a straight path reads as an arc)")
    # Unplanned stops along the way (a guide who halts mid-corridor).
    pause_per_m: float = Field(0.0, ge=0.0, description="expected pauses per metre of path between visited rooms")
    pause_s: float = Field(5.0, ge=0.0, description="seconds of each such pause")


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
    trajectory_frame: Literal["base", "laser"] = Field(
        "base", description="frame of the per-scan trajectory (semmap map --trajectory, the Kümmerle relations of "
        "benchmarks/mapping/slam_relations.py): 'base' = the robot base (each scan at its node's pose ⊕ its "
        "registration), 'laser' = that pose ⊕ the laser mounting (ScanEvent.laser_pose, from the bag's /tf_static "
        "or CARMEN's robot_frontlaser_offset), the frame of the corrected logs' FLASER poses, which FR079's relations "
        "are in; the same on a log whose laser sits at the base (mapping/map_export.py, trajectory)"
    )


class ScanMatchConfig(_Section):
    """2D scan registration (``mapping/filter/scan_matching.py``), read by step 1 (a node's odometry edge) and
    step 1b (region matches): point-to-line ICP plus an optional multi-resolution correlative search (Olson 2009).
    The paper (§IV-A.2) only says an edge is accepted "upon convergence of the scan-match routine"; the
    thresholds below define convergence."""

    max_iterations: int = Field(30, ge=1)
    max_correspondence_distance: float = Field(0.5, gt=0.0, description="metres; pairs farther apart are trimmed")
    huber_delta: float = Field(0.05, gt=0.0, description="metres; Huber kernel width on point-to-line residuals")
    normal_neighbours: int = Field(5, ge=3, description="reference neighbours fitted by PCA for each normal")
    normal_max_spread: float = Field(0.5, gt=0.0, description="metres; farther neighbours make a normal invalid")
    translation_tolerance: float = Field(1e-4, gt=0.0, description="metres; stop when the step is smaller")
    rotation_tolerance: float = Field(1e-4, gt=0.0, description="radians; stop when the step is smaller")
    inlier_distance: float = Field(0.1, gt=0.0, description="metres; a point within this of the reference is an inlier")
    min_fitness: float = Field(0.6, ge=0.0, le=1.0, description="inlier fraction needed to call a match converged")
    max_rmse: float = Field(0.05, gt=0.0, description="metres; inlier point-to-line RMSE needed to converge")
    min_conditioning: float = Field(
        0.05, ge=0.0, description="smallest/largest eigenvalue of the translational Hessian; below = degenerate"
    )
    min_points: int = Field(20, ge=3, description="fewer returns than this in either scan: not converged")
    residual_std_floor: float = Field(0.01, gt=0.0, description="metres; floor on the residual std in the information")
    correlative: Literal["off", "auto", "always"] = Field(
        "auto", description="auto: run the correlative search only when ICP from the initial guess fails"
    )
    search_window_xy: float = Field(1.5, gt=0.0, description="metres, half-width of the correlative window")
    search_window_theta_deg: float = Field(30.0, gt=0.0, description="degrees, half-width of the rotation window")
    search_step_theta_deg: float = Field(1.0, gt=0.0, description="degrees between correlative rotations")
    search_resolution: float = Field(0.05, gt=0.0, description="metres; fine grid of the correlative search")
    search_coarse_factor: int = Field(4, ge=2, description="fine cells per coarse cell side (branch and bound)")
    search_sigma: float = Field(0.1, gt=0.0, description="metres; std of the correlative likelihood field")


class RegionConfig(_Section):
    """Algorithm 1 step 1a, region allocation: probabilistic spectral bisection of the current region
    (ICRA 2014 §IV-A.1, eq. 6; Blanco et al. 2006), or the old framework's fixed-size regions."""

    alpha: float = Field(
        100.0, gt=0.0, description="eq. 6 P = 1/(1+alpha*Nc^3); the paper gives no value (the choice: "
        "docs/semantic-graph.md)"
    )
    door_alpha: float | None = Field(
        None, gt=0.0, description="eq. 6 alpha for a cut that follows the doorways the robot drove through "
        "(doorways section; None = alpha, the paper's single alpha)"
    )
    open_alpha: float | None = Field(
        None, gt=0.0, description="eq. 6 alpha for a cut whose path crossing has no doorway on or beside it "
        "(None = alpha); a cut without a crossing, or with a doorway inside a side, keeps alpha"
    )
    min_nodes: int = Field(2, ge=1, description="a bisection leaving a side smaller than this is not proposed")
    similarity: Literal["points", "area", "visibility", "mixed"] = Field(
        "visibility", description="the node similarity matrix the cut is computed on. points: the paper's laser "
        "point overlap of single node scans (Blanco et al.); area: Dice overlap of the free space sensed by all "
        "scans of each node (mapping/sensed_area.py); visibility: either node's position lies in the other's beams "
        "(mapping/filter/covisibility.py); mixed: the mean of points and visibility"
    )
    overlap_radius: float = Field(
        0.1, gt=0.0, description="metres; laser points closer than this overlap (points similarity). Below a wall's "
        "thickness, so the two faces of a shared wall do not count as the same place"
    )
    visibility_margin: float = Field(0.3, ge=0.0, description="metres a position must lie short of the beam's return")
    visibility_aperture: float = Field(
        1.3, ge=0.0, description="metres; a position seen through a narrower opening (a doorway) is not co-visible"
    )
    visibility_open_range: float = Field(8.0, gt=0.0, description="metres a beam without a return is taken to see")
    area_resolution: float = Field(0.2, gt=0.0, description="metres; raster of the sensed area")
    area_max_range: float = Field(8.0, gt=0.0, description="metres; free space farther than this is not counted")
    baseline: Literal["none", "fixed"] = Field(
        "none", description="fixed = the old framework (Walter et al. 2013): sequential regions of baseline_nodes "
        "nodes, edges without merges, instead of bisection"
    )
    baseline_nodes: int = Field(
        5, ge=1, description="old framework: nodes per sequential region (paper: unstated; 5 m at 1 m spacing)"
    )
    excursion_alpha: float | None = Field(
        None, gt=0.0, description="beyond the paper: nodes visited between going through a doorway and coming back "
        "out by the same one (doorways section) are split off with P = 1/(1+excursion_alpha*r^3), r their "
        "size-normalised cut (mapping/filter/regions.py excursion_ratio), before the spectral cut is drawn; "
        "None = off (the paper)"
    )
    excursion_max_nodes: int = Field(8, ge=2, description="nodes; a longer excursion is left to the spectral cut")
    excursion_door_distance: float = Field(
        1.5, gt=0.0, description="metres between the doorway stretches going in and coming out for them to be "
        "one door"
    )
    uniform_alpha: float | None = Field(
        None, gt=0.0, description="beyond the paper: eq. 6 alpha for a cut whose every path crossing is as wide as "
        "the path either side of it (doorways section, Passages.uniformity: the space goes on through the cut, as "
        "in a hall or corridor; checked before door_alpha / open_alpha); None = off (the paper)"
    )
    uniform_ratio: float = Field(
        1.1, gt=1.0, description="a crossing is uniform when the passages of the uniform_reach stretches either side "
        "of it are within this factor of its own (and it is no doorway)"
    )
    uniform_reach: int = Field(2, ge=1, description="stretches of path read on each side of a crossing")
    visibility_narrowing: float | None = Field(
        None, gt=1.0, description="beyond the paper: a position seen through an opening narrower than "
        "visibility_narrowing_aperture is not co-visible either when the seeing node's own lateral clearance "
        "(doorways section) is at least this many times the opening (a gap in a partial wall seen from a wide room; "
        "a corridor seen along from inside is as wide as the node's own space); mapping/filter/covisibility.py; "
        "None = off"
    )
    visibility_narrowing_aperture: float = Field(
        2.0, gt=0.0, description="metres; openings narrower than this are read by visibility_narrowing"
    )
    peek_regions: bool = Field(
        False, description="beyond the paper: at the end of the tour, a node the robot reached through a doorway "
        "and left at once back out through it, turning round (a one-node excursion: Passages.excursions, "
        "excursion_door_distance; the stretches before and after it no doorways; its two neighbours see each "
        "other), becomes a region of its own, which eq. 6 cannot propose (min_nodes); mapping/filter/peeks.py; "
        "False = off (the paper)"
    )
    visibility_narrowing_returns: bool = Field(
        False, description="with visibility_narrowing: the narrow opening is bounded by beams with a return only (a "
        "beam with no return reaches visibility_open_range only because nothing came back; beside the line of sight "
        "to a point farther than that, down a long hall, it is no edge of a gap); mapping/filter/covisibility.py; "
        "False = every beam stopping short bounds it"
    )
    door_stay_alpha: float | None = Field(
        None, gt=0.0, description="beyond the paper: when the newest node lies just past a doorway (doorways "
        "section; mapping/filter/doorways.py Passages.past_door), the current region's older nodes are split off "
        "with P = 1/(1+door_stay_alpha*r^3), r the newest node's mean similarity to the door_stay_reach nodes "
        "before it farther than excursion_door_distance from the door (mapping/filter/regions.py door_stay_cut), before the spectral cut is drawn: a room entered "
        "briefly gets its region while the robot is in it; None = off (the paper)"
    )
    door_stay_reach: int = Field(5, ge=1, description="nodes before the newest read by door_stay_alpha's r")
    door_stay_rejoin: float | None = Field(
        None, gt=0.0, description="beyond the paper: with door_stay_alpha, when the door-stay cut is accepted, the "
        "split-off nodes were entered through a doorway, the robot came back out by the same door (within "
        "excursion_door_distance, passed the other way) and the newest node sees the region they were entered from (its mean similarity "
        "to that region's door_stay_reach nodes just before the entry is at least this), the newest node joins that "
        "region instead of staying alone: a corridor left for a room and come back to stays one region "
        "(mapping/filter/door_stay.py); None = off (the newest node stays alone)"
    )
    visibility_corridor: float | None = Field(
        None, gt=0.0, description="beyond the paper: with the visibility similarity, a position seen through an "
        "opening narrower than visibility_aperture is still co-visible when the opening is at least this times the "
        "wider of the two nodes' own lateral clearances (doorways section): both stand in a corridor narrower than "
        "a door and see along it, not through a doorway (mapping/filter/covisibility.py); None = off (every "
        "opening narrower than visibility_aperture is a doorway)"
    )
    door_stay_peek: bool = Field(
        False, description="beyond the paper: with door_stay_alpha and door_stay_rejoin, a node the robot reaches "
        "through a doorway and leaves at once back out by the same door (both stretches narrower than a door, within "
        "excursion_door_distance, passed the other way) that the place it came from does not see (its door-stay r "
        "below door_stay_rejoin) is a room of one node: no door-stay cut is drawn at the next node (on the side of "
        "the door the place it came from is), and when the cut at the node peeked into left it alone, the next node "
        "joins the region it came from (its mean similarity to that region's door_stay_reach nodes before the peek "
        "at least door_stay_rejoin) and the node keeps its one-node region (mapping/filter/door_stay.py); False = off"
    )
    door_stay_peek_borrow: bool = Field(
        False, description="beyond the paper: with door_stay_peek, the one-node region it leaves behind the door reads "
        "its category and label beliefs together with the region it was entered from (the two regions' factor sums "
        "combined, its own node counted once) while it holds that one node; a one-node region's own evidence is one "
        "scan at the door (mapping/semantics/borrowed_belief.py); False = off (its own node's factors only)"
    )
    label_cut_alpha: float | None = Field(
        None, gt=0.0, description="beyond the paper: eq. 6 alpha (at most) for a spectral cut of the current region "
        "whose two sides are heard as different kinds of place: each side's category is that of the heard labels on "
        "its nodes (sum of rho of one category at least label_cut_mass) or else of its classifier outputs alone, at "
        "least one side is heard and the two categories differ (mapping/filter/label_cut.py); None = off"
    )
    label_cut_mass: float = Field(
        0.5, gt=0.0, description="with label_cut_alpha: the sum of rho of one category's labels a side needs to count "
        "as heard (an egocentric label is language.egocentric_correspondence)"
    )
    label_cut_looks: bool = Field(
        False, description="with label_cut_alpha: a cut between a heard side and a side read by its classifier "
        "outputs also needs the two sides' own appearance categories to differ (mapping/filter/label_cut.py); "
        "False = the heard category against the other side's looks alone"
    )
    door_stay_unseen: Literal["none", "spectral", "near"] = Field(
        "none", description="beyond the paper: with door_stay_alpha, the door-stay cut at a node past a doorway none of "
        "whose region's older nodes stands farther than excursion_door_distance from the door (nothing behind the "
        "door to read r from; a gap between furniture inside a room the robot has just entered): 'none' = r is 0 "
        "(the cut is certain), 'spectral' = no door-stay cut is drawn there (eq. 6's spectral cut decides; the draw "
        "is made all the same), 'near' = r is the mean similarity to the door_stay_reach newest older nodes at any "
        "distance (mapping/filter/door_stay.py, unseen_door)"
    )
    door_stay_exit_room: bool = Field(
        False, description="beyond the paper: with door_stay_alpha, when the newest node ends a short excursion of the "
        "current region (in through a doorway and back out by the same door, min_nodes to excursion_max_nodes nodes) "
        "that does not start the region (the door-stay draw on the way in refused), the door-stay cut drawn at the "
        "newest node moves the excursion's nodes only and reads its r off them (the same single draw); the newest "
        "node stays in the current region (mapping/filter/room_exit.py); False = off (all older nodes move)"
    )
    door_stay_wall: float | None = Field(
        None, gt=0.0, description="beyond the paper: with door_stay_alpha, metres; the door-stay cut is drawn only "
        "at a doorway that is a gap in a wall: in the scans around the door (at the particle's estimates) the "
        "obstacles at both jambs go on along the line through them for this long beyond each (a gap between "
        "furniture inside a room is not; mapping/filter/door_walls.py); None = every doorway"
    )
    door_stay_closure: float | None = Field(
        None, gt=0.0, description="beyond the paper: with door_stay_alpha, metres; the door-stay cut is drawn only "
        "at a doorway that is the only way through: closing the gap between its jambs separates the node before the "
        "door from the newest in the free space the scans around the door sensed within this radius (past a gap "
        "between furniture the free space goes round it; mapping/filter/door_closure.py); None = every doorway"
    )


class DoorwayConfig(_Section):
    """Doorway evidence (beyond the paper): the passages the robot drove through narrower than a door, read by
    region allocation (step 1a, ``regions.door_alpha`` / ``open_alpha``) and by merges (step 1c,
    ``merge.door_refusal``); ``mapping/filter/doorways.py``."""

    width: float = Field(
        1.3, gt=0.0, description="metres; a passage the robot drove through narrower than this is a doorway "
        "(its lateral clearance; the same 1.3 m as regions.visibility_aperture)"
    )
    slab: float = Field(
        0.25, gt=0.0, description="metres; half-depth of the slab across the laser whose points measure the clearance"
    )
    corridor_ratio: float | None = Field(
        None, gt=0.0, lt=1.0, description="beyond the paper: in region allocation (step 1a) a passage is also a "
        "doorway when narrower than this times the corridor the tour runs along (the median of the path's finite "
        "passages so far, once there are corridor_stretches of them), at most DOUBLE_DOOR_M (2.44 m, two 48 in "
        "door leaves, IBC 2018 1010.1.1): a door wider than doorways.width in a wide corridor; "
        "mapping/filter/corridor_doors.py; None = off, doorways.width alone"
    )
    corridor_stretches: int = Field(
        50, ge=1, description="finite path stretches (about metres) before corridor_ratio's corridor width is read"
    )
    corridor_hall_merge: bool = Field(
        False, description="with corridor_ratio, the end-of-tour hall merge (merge.uniform_hall) reads the same "
        "widened doorway width as region allocation (mapping/filter/corridor_doors.py); False = doorways.width"
    )
    hall_ratio: float | None = Field(
        None, gt=0.0, lt=1.0, description="beyond the paper: in region allocation (step 1a) a passage is also a "
        "doorway when narrower than this times the width of the hall the particle's current region runs along "
        "(Passages.hall_width, as merge.uniform_hall reads it; None in a room or open space), at most DOUBLE_DOOR_M "
        "(2.44 m): a door opening off a corridor is at most half as wide as it (IBC 2018 1005.7.1: a door in any "
        "position reduces the required width by no more than one-half), so 0.5; mapping/filter/corridor_doors.py "
        "hall_doors; None = off"
    )


class PoseGraphConfig(_Section):
    """Algorithm 1 step 2, the metric update: each particle's pose graph on iSAM2 (§IV-B, eq. 12). Odometry sigma
    grows with the motion, with a floor."""

    prior_sigmas: tuple[float, float, float] = Field((1e-3, 1e-3, 1e-3), description="anchor of the first node")
    odom_trans_per_m: float = Field(0.05, ge=0.0, description="x/y sigma per metre travelled")
    odom_rot_per_rad: float = Field(0.05, ge=0.0, description="theta sigma per radian turned")
    odom_rot_per_m: float = Field(0.01, ge=0.0, description="theta sigma (rad) per metre travelled")
    odom_trans_floor: float = Field(0.01, gt=0.0, description="metres; minimum x/y sigma")
    odom_rot_floor: float = Field(0.005, gt=0.0, description="radians; minimum theta sigma")
    constraint_huber: float | None = Field(
        1.345, gt=0.0, description="Huber threshold (in sigmas) on scan-match constraints; None = Gaussian"
    )
    relinearize_threshold: float = Field(
        0.03, gt=0.0, description="iSAM2 relinearisation threshold (the choice: docs/semantic-graph-core.md)"
    )
    relinearize_skip: int = Field(1, ge=1, description="iSAM2: relinearise every this many updates")
    batch_odometry: bool = Field(
        False, description="odometry nodes wait in the graph's buffer and enter iSAM2 together when the graph is next "
        "read (a covariance, a constraint, the periodic refresh), the newest node's estimate meanwhile its odometry "
        "prediction (the exact solution of a chain extension); False = one iSAM2 update per node. It changes the "
        "maps, since iSAM2's thresholds depend on update batching (docs/semantic-graph-core.md)"
    )
    factorization: Literal["QR", "CHOLESKY"] = Field(
        "QR", description="iSAM2 elimination; QR survives ill-conditioned information (CSAIL, degenerate scans)"
    )
    refresh_every: int = Field(25, ge=1, description="nodes between full re-reads of a particle's iSAM2 estimate")
    odometry_heading_sigma_scale: float | None = Field(
        None, gt=0.0, description="calibrated odometry: every consecutive edge's heading sigma (registered or motion "
        "model) times this in the pose graph, in PCM's and odometry_chi2's dead-reckoned chain (instead of the motion "
        "model x closures.odometry_sigma_scale), and the closure likelihood (robust_backend.likelihood_scale) enters "
        "the weight with either back end; fitted 3.5 on the Intel and FR079 corrected logs (mapping/filter/"
        "pose_graph.py, calibrated_sigmas; None = off, the registered edges' own sigmas)"
    )
    finish_local_radius: float | None = Field(
        None, gt=0.0, description="metres: at the end of the stream every node of the exported (ML) particle is "
        "scan matched (ICP from its final estimate) to its finish_local_pairs nearest earlier nodes (two or more "
        "back) within this radius; each match that converges within finish_local_max_shift_m / "
        "finish_local_max_turn_deg of the estimate becomes a constraint, and the whole graph is re-solved "
        "(Levenberg-Marquardt): the revisits no region edge linked, closed locally (mapping/filter/final_refine.py; "
        "None = off, the filter's graph as it ends)"
    )
    finish_local_pairs: int = Field(6, ge=1, description="nodes each node is matched to by finish_local_radius")
    finish_local_max_shift_m: float = Field(
        0.3, gt=0.0, description="metres: a finish_local_radius match farther than this from the estimate is dropped"
    )
    finish_local_max_turn_deg: float = Field(
        6.0, gt=0.0, description="degrees: a finish_local_radius match turned farther than this from the estimate is "
        "dropped"
    )
    finish_local_sigma_xy: float = Field(0.05, gt=0.0, description="metres, x/y sigma of a finish_local_radius constraint")
    finish_local_sigma_theta_deg: float = Field(
        1.0, gt=0.0, description="degrees, heading sigma of a finish_local_radius constraint"
    )


class UrbanConfig(_Section):
    """Semantic communities of a city drive (Urban-paper §3-4; docs/urban.md lists each deviation)."""

    # Entities (§3.1): connected components of each class, at most two per class (paper).
    max_entities_per_class: int = Field(2, ge=1, description="paper: at most two entities per class")
    min_entity_fraction: float = Field(
        0.0015, ge=0.0, lt=1.0, description="blobs below this share of the image are noise (paper: unstated)"
    )
    connectivity: int = Field(8, description="8 = Moore neighbourhood, as the paper's boundary tracing")
    pixel_stride: int = Field(2, ge=1, description="use every n-th row/column of label and depth (speed; paper: 1)")
    # Centroids (§3.1): depth = f·B/d, median of valid pixels; monocular fallback when no depth exists.
    max_depth: float = Field(80.0, gt=0.0, description="metres; farther or invalid (sky) pixels are clipped here")
    monocular: Literal["auto", "image_plane", "flat_ground"] = Field(
        "auto", description="centroids when a frame has no depth (CamVid): not in the paper. auto = flat_ground on a "
        "route without any depth, image_plane for depth-less frames of, or queries against, a route with depth "
        "(docs/urban.md gives the choice)"
    )
    camera_height: float = Field(1.5, gt=0.0, description="metres, for the flat-ground fallback")
    image_plane_scale: float = Field(20.0, gt=0.0, description="metres per image width, image-plane fallback")
    sgbm_num_disparities: int = Field(128, ge=16, multiple_of=16)
    sgbm_block_size: int = Field(5, ge=1)
    # Descriptors (§4.2 Cases 1-4) and similarity (eq. 1, 4, 5).
    descriptor: Literal["case1", "case2", "case3", "case4"] = Field("case2", description="paper's best: Case 2")
    similarity: Literal["l2", "sad", "jaccard"] = Field("l2", description="paper's best: L2-score (eq. 1)")
    # Graph: the paper's dense M, or kNN + temporal window for scale (not in the paper).
    graph: Literal["dense", "knn"] = "knn"
    knn: int = Field(15, ge=1, description="nearest neighbours per frame in descriptor space")
    temporal_window: int = Field(8, ge=0, description="each frame linked to the next this many frames")
    exact_knn_max_frames: int = Field(
        20000, ge=1, description="above this the kNN searches among 5,000 keyframes (one process) or in a faiss "
        "IVF index (mapping.batch.communities, the extra semmap[faiss])",
    )
    knn_exclude: int = Field(
        0, ge=0, description="frames; kNN neighbours only beyond ±this many frames in time, so kNN edges reach "
        "other visits (not in the paper; 0 = any frame)"
    )
    descriptor_smoothing: int = Field(
        0, ge=0, description="frames; each D_v averaged over ±this many frames before the graph (not in the paper; 0 = off)"
    )
    temporal_weight: float | None = Field(
        None, gt=0.0, description="kNN graph: an edge between frames within the temporal window weighs this × its "
        "similarity (route contiguity vs appearance; not in the paper). None = 4 with the γ sweep's revisit rule, "
        "else 1 (plain similarity); see route_edge_weight"
    )
    # Communities (eq. 2): Leiden (paper) or Louvain, best modularity over seeds.
    algorithm: Literal["leiden", "louvain"] = Field("leiden", description="paper: Leiden (LeCDA)")
    implementation: Literal["igraph", "leidenalg"] = "igraph"
    resolution: float | None = Field(None, gt=0.0, description="gamma of eq. 2; None = sweep (paper ref [39])")
    resolution_rule: Literal["modularity", "revisit_modularity"] = Field(
        "revisit_modularity", description="sweep: keep the partition of max plain modularity on the whole graph, or on "
        "the edges beyond the temporal window only (descriptor links, not route contiguity; not in the paper)"
    )
    sweep: tuple[float, ...] = Field(
        tuple(round(2.0 ** (k / 3.0), 3) for k in range(-10, 4)), description="γ grid, log-spaced 0.1..2 with 1"
    )
    seed: int = 0
    n_seeds: int = Field(5, ge=1, description="runs with seeds seed..seed+n-1; the max-modularity one is kept")
    # Workers for per-frame feature extraction (I/O + connected components).
    workers: int = Field(2, ge=1)

    @property
    def route_edge_weight(self) -> float:
        """The temporal-window edge weight in use. Its default goes with the revisit rule: a strong route chain
        keeps each swept partition a union of route stretches, and the rule picks the γ whose unions explain
        the revisit links (chosen on held-out CamVid sequences, docs/urban.md). With a fixed γ or the plain rule
        the graph stays the plain similarity graph (a fixed γ = 1 would over-split a weighted chain)."""
        if self.temporal_weight is not None:
            return self.temporal_weight
        return 4.0 if self.resolution is None and self.resolution_rule == "revisit_modularity" else 1.0


class EdgeProposalConfig(_Section):
    """Algorithm 1 step 1b, edge proposals: region edges sampled from the spatial-semantic prior
    (ICRA 2014 §IV-A.2, eq. 7-11); each sampled edge is then scan-matched (``region_match``)."""

    gamma: float = Field(0.3, gt=0.0, description="eq. 9 distance bias of 1/(1+gamma d^2) (paper: 0.3)")
    radius: float = Field(
        12.0, gt=0.0, description="metres; only regions whose mean nodes are this close are proposed "
        "(eq. 9 gives < 0.03 beyond it; keeps the cost flat as the tour grows)"
    )
    distance: Literal["mean_nodes", "nearest_node", "nearest_pair"] = Field(
        "nearest_pair",
        description="eq. 8-9 distance: between mean nodes (paper), from R_i's mean node to R_j's nearest node, "
        "or between the two regions' closest pair of nodes (the match is then anchored at that pair)",
    )
    semantic_prior_floor: float = Field(
        1.0, ge=0.0, le=1.0, description="p_s of eq. 10-11 becomes floor + (1 - floor) * cosine (0 = the paper; "
        "1 = no semantic prior)"
    )
    max_proposals: int = Field(8, ge=0, description="at most this many sampled edges are scan-matched per new region")
    current_proposals_every: int = Field(
        0, ge=0, description="the current region also proposes edges each time it has grown by this many nodes "
        "(0 = only new regions propose, the paper)"
    )
    finish_proposals: Literal["current", "edges", "merge"] = Field(
        "edges", description="at the end of the tour: every region, oldest first, proposes edges once more after the "
        "current region's usual round (edges: merge test only for the current region); only the current region "
        "proposes and is merge-tested (current); or every region is merge-tested too (merge). Beyond the paper, "
        "whose edges are drawn once, when a region is created (docs/semantic-graph.md)",
    )


class PlaceRecognitionConfig(_Section):
    """Step 1b, a second proposal source (beyond the paper): edges to regions whose nodes look like R_i's by a
    rotation-invariant submap descriptor (Scan Context in a cKDTree, ``mapping/filter/place_recognition.py``), at
    any distance, the match starting from the descriptor's alignment."""

    enabled: bool = Field(False, description="propose appearance edges; off = the spatial prior only (the paper)")
    max_distance: float = Field(0.35, gt=0.0, le=1.0, description="largest Scan Context distance of a match")
    min_separation: int = Field(30, ge=1, description="nodes; a place match is searched among older nodes only")
    candidates: int = Field(5, ge=1, description="look-alike nodes a node's descriptor proposes (nearest first)")
    prior: float = Field(1.0, gt=0.0, le=1.0, description="eq. 7a probability of an edge proposed by appearance")
    submap_nodes: int = Field(
        3, ge=0, description="nodes either side along the odometry chain whose scans join a node's descriptor "
        "(a 180° laser sees half the circle; more nodes fill it)"
    )
    max_heading_gap_deg: float | None = Field(
        None, gt=0.0, le=180.0, description="degrees; refuse a place match whose descriptor heading differs from "
        "the registered odometry chain's relative heading of the two nodes by more than this (a corridor turned by "
        "90° looks alike; the chain's heading drifts far less). None = no heading test"
    )
    max_range: float = Field(
        10.0, gt=0.0, description="metres; the descriptor's outer ring (Scan Context's 20 rings span this): a hall "
        "wider than the default 10 m (FR clinic) is told apart by its far walls"
    )
    submap_fitness: float | None = Field(
        None, ge=0.0, le=1.0, description="verify a converged appearance proposal against local submaps "
        "(closure_submaps' score, chain, ambiguity and free-space tests at this score) before it becomes a constraint; "
        "spatial proposals are left as they are. None = as any other proposal (closures.submap_fitness, when set, "
        "verifies every proposal and takes precedence)"
    )
    submap_tests: Literal["all", "chain_ambiguity"] = Field(
        "all", description="which of the submap tests refuse an appearance proposal (submap_fitness set): all of them, "
        "or only the chain of agreeing scans and the ambiguity test (FR clinic's sparse scans of wide halls score 0.26-"
        "0.36 and meet free space at the right pose, while look-alikes fail the chain or are ambiguous)"
    )
    turned_alternative_ratio: float | None = Field(
        None, gt=0.0, le=1.0, description="also score an appearance proposal's current submap at the match pose turned "
        "by 180° about the submap's centroid (refined over the ambiguity landscape's ±2 m, ±10°); when that scores at "
        "least this share of the match's peak the match is ambiguous and refused (a straight corridor fits itself "
        "reversed; the ambiguity window never reaches the turn). None = no turned alternative"
    )
    turned_alternative_pivot: Literal["centroid", "node"] = Field(
        "centroid", description="what the turned alternative turns about: the current submap's centroid, or the "
        "current node itself (a 180° laser's submap lies ahead of its robot, so its centroid is no centre of symmetry)"
    )
    turned_alternative_window_m: float = Field(
        2.0, gt=0.0, description="metres; translation half-width over which the turned alternative is refined (at most "
        "the match's window; ACES's 186-270 look-alike lies 3.9 m from its turned truth)"
    )
    spatial_fallback: bool = Field(
        False, description="an appearance match of a region the spatial prior also proposed that does not converge or "
        "fails the submap tests (submap_fitness) is matched again as the spatial proposal it displaced (the particle's "
        "estimate, the covariance window), unverified as without place recognition (mapping/filter/place_fallback.py)"
    )
    heading_sigma0_deg: float | None = Field(
        None, gt=0.0, description="degrees; refuse, for a particle, a converged appearance match whose heading differs "
        "from the particle's estimate of the two nodes' relative heading by more than heading_bound_sigmas x (this + "
        "heading_drift_deg_per_sqrt_m x sqrt(path, m) + heading_drift_deg_per_sqrt_deg x sqrt(turn, deg)), path and "
        "turn the registered chain leaves between the two nodes through the particle's closures (since its last "
        "closure, on a revisit; mapping/filter/place_heading.py). None = no such test"
    )
    heading_drift_deg_per_sqrt_m: float = Field(
        1.5, ge=0.0, description="degrees per sqrt(metre); the estimate's heading drift with the chain its closures "
        "leave open (heading_sigma0_deg set)"
    )
    heading_drift_deg_per_sqrt_deg: float = Field(
        0.0, ge=0.0, description="degrees per sqrt(degree); its drift with that chain's accumulated turn "
        "(heading_sigma0_deg set)"
    )
    heading_bound_sigmas: float = Field(3.0, gt=0.0, description="sigmas of the place heading bound")
    heading_chain_admits: bool = Field(
        False, description="with heading_sigma0_deg: a match the particle's estimate refuses is admitted all the same "
        "when its heading agrees with the registered chain's within the same bound at the chain's path between the "
        "two nodes (closures.heading_sigma0_deg's test; a particle folded by a wrong closure otherwise refuses the "
        "right closures that would unfold it)"
    )
    max_proposals_per_round: int | None = Field(
        None, ge=1, description="at most this many appearance proposals per proposal round (a particle's round of "
        "edges from R_i), the nearest by descriptor distance first, and so at most this many region matches and "
        "submap verdicts of appearance per round (fewer than edges.max_proposals: a speed cap; a region it drops is "
        "left to the spatial prior). None = edges.max_proposals, as before"
    )
    remember_refusals: Literal["verdict", "any"] | None = Field(
        None, description="an appearance proposal's pair of nodes once refused is not proposed again, for any particle "
        "(mapping/filter/place_memory.py; a speed option): 'verdict' a pair whose match converged and failed the place "
        "submap tests, 'any' also one whose match did not converge; remembered once both submaps are whole. None = "
        "every pair each time, as before"
    )


class SearchWindowConfig(_Section):
    """Step 1b: the correlative search window of a region match (a proposed edge's scan match), sized by the
    two nodes' pose covariance, 3 sigma clipped to [min, max]."""

    xy_min: float = Field(1.0, gt=0.0, description="metres; smallest correlative window of a region match")
    xy_max: float = Field(4.0, gt=0.0, description="metres; largest (3 sigma of the relative pose, clipped)")
    theta_min_deg: float = Field(20.0, gt=0.0, description="degrees; smallest rotation window")
    theta_max_deg: float = Field(60.0, gt=0.0, description="degrees; largest rotation window")
    grow_xy_max: float | None = Field(
        None, gt=0.0, description="covariance-grown loop search (Karto/Cartographer style): region-edge candidates "
        "lie within edges.radius plus 3 sigma of R_i's node's marginal position (the uncertainty accumulated since "
        "the last closure), and a match window is 3 sigma of the relative pose clipped at this (metres) and at "
        "grow_theta_max_deg instead of xy_max / theta_max_deg (None = the fixed window)"
    )
    grow_theta_max_deg: float = Field(
        90.0, gt=0.0, description="degrees; the largest rotation window of the covariance-grown search"
    )


class RegionMatchConfig(_Section):
    """Step 1b, the scan-match check of a proposed edge: "upon convergence of the scan-match routine, the edge is
    accepted" (§IV-A.2). A region's cloud is matched against the other's (``mapping/filter/region_matching.py``);
    the thresholds below define convergence, and a converged match becomes a pose-graph constraint."""

    scan_nodes: int = Field(12, ge=1, description="nodes nearest the mean node whose scans form a region's cloud")
    fitness: float = Field(
        0.45, ge=0.0, le=1.0, description="inlier share a region-to-region match needs (two regions rarely cover the "
        "same extent, so less than scan_match.min_fitness for scan pairs)"
    )
    accept_degenerate: bool = Field(
        False, description="accept a region match that is degenerate along one direction (a corridor) as a region "
        "edge; its pose-graph constraint leaves that direction free (sigma degenerate_sigma)"
    )
    degenerate_sigma: float = Field(2.0, gt=0.0, description="metres; sigma along a degenerate match's weak direction")
    sigma_xy: float = Field(0.1, gt=0.0, description="metres; covariance floor of a region-edge constraint")
    sigma_theta: float = Field(0.035, gt=0.0, description="radians (2 deg); covariance floor, see sigma_xy")
    workers: int | None = Field(
        None, ge=1, description="processes for the region matches of one proposal round, this one included "
        "(None: the available cores, at most 2; 1 in a multiprocessing child). Changes the wall time only: the "
        "results are the same for any value (mapping/filter/match_workers.py)"
    )
    chain_cloud: bool = Field(
        False, description="build a region's cloud from the registered odometry chain: each run of consecutive "
        "cloud nodes (gaps up to chain_gap nodes) is posed by composing the consecutive scan-match edges from one "
        "anchor node, and only the anchor is placed by the particle's estimate, so a map bent by an earlier closure "
        "does not bend the cloud (mapping/filter/region_matching.py; off = every scan at the particle's estimate)"
    )
    chain_gap: int = Field(
        5, ge=0, description="chain_cloud: nodes outside the cloud a run of its nodes may pass through along the chain"
    )


class ClosureConfig(_Section):
    """Step 1b, closure verification (beyond the paper, which accepts every converged match): a match must pass
    local submap tests before it becomes a constraint (``mapping/filter/closure_submaps.py``), and after the
    update the closures inconsistent with the pose graph or with each other leave it (``mapping/filter/closures.py``,
    ``closure_verification.py``). Each test is off (None) by default."""

    residual_chi2: float | None = Field(
        None, gt=0.0, description="after the update, a new region-edge constraint whose squared Mahalanobis error "
        "exceeds this is removed again, worst first (None = keep every converged match, the paper)"
    )
    pcm_chi2: float | None = Field(
        None, gt=0.0, description="pairwise consistency maximisation over all of a particle's region-edge "
        "constraints after each round that added one: two closures are consistent when the cycle they close with "
        "the odometry has squared Mahalanobis error at most this; closures outside the largest consistent set are "
        "removed, old ones with their region edge (mapping/filter/closure_verification.py; None = off, the paper)"
    )
    odometry_sigma_scale: float = Field(
        3.0, gt=0.0, description="PCM: the odometry cycle's sigmas are the motion model's (pose_graph) times this, "
        "for systematic drift the random-walk model leaves out"
    )
    refuted_log_weight: float = Field(
        -2.0, le=0.0, description="log-weight a particle gains per closure PCM refutes (pcm_chi2 set): a particle "
        "that accepted an inconsistent closure loses weight"
    )
    submap_fitness: float | None = Field(
        None, gt=0.0, le=1.0, description="a converged region match becomes a constraint only when the current node's "
        "local submap (submap_nodes either side along the odometry chain) has this share of inliers on the "
        "reference node's, a chain of chain_nodes consecutive scans agrees and no second peak reaches "
        "ambiguity_ratio of the best (mapping/filter/closure_submaps.py; None = off, the paper)"
    )
    submap_nodes: int = Field(10, ge=1, description="nodes either side of a node in its verification submap")
    chain_nodes: int = Field(3, ge=1, description="consecutive agreeing scans a verified closure needs")
    ambiguity_radius: float = Field(
        0.5, gt=0.0, description="metres; correlative peaks farther apart than this are different places"
    )
    ambiguity_ratio: float = Field(
        0.9, gt=0.0, le=1.0, description="a second peak (or a second place in the same round) scoring this share of "
        "the best makes the closure ambiguous: not accepted"
    )
    conflict_max: float = Field(
        0.05, ge=0.0, le=1.0, description="largest share of one verification submap's points that may fall where the "
        "other submap's beams saw free space"
    )
    node_conflict_max: float = Field(
        0.1, ge=0.0, le=1.0, description="largest share of any one scan of the current submap, at the pose the "
        "closure implies for it, that may fall where the reference submap saw free space"
    )
    conflict_mode: Literal["share", "runs"] = Field(
        "share", description="free-space conflict of the submap tests: 'share' = the share of points where the other "
        "submap's beams passed (conflict_max, node_conflict_max); 'runs' = the longest connected run "
        "of points lying in cells the other submap's scans repeatedly saw empty and never hit (a contradicting wall, "
        "not scattered clutter), refused from conflict_run metres (mapping/filter/closure_submaps.py)"
    )
    conflict_run: float = Field(
        1.1, gt=0.0, description="metres; with conflict_mode 'runs', a run of contradicting points this long "
        "(in the submap or in one scan of the chain) refuses the closure"
    )
    free_misses: int = Field(
        3, ge=1, description="with conflict_mode 'runs', a cell is seen empty when the beams of at least this "
        "many scans of the submap crossed it and no scan of it hit a cell within free_clearance"
    )
    free_clearance: float = Field(
        0.3, ge=0.0, description="metres; with conflict_mode 'runs', empty cells lie at least this far from "
        "any of the submap's returns (a beam grazing a wall sees the cells beside it free; a wall the other pass "
        "registered a few centimetres off would lie there)"
    )
    odometry_chi2: float | None = Field(
        None, gt=0.0, description="a converged region match whose cycle with the dead-reckoned odometry between its "
        "two nodes (the motion model's sigmas x odometry_sigma_scale, the closure at the constraint floor "
        "region_match.sigma_xy / sigma_theta) has squared Mahalanobis error above this is refused before it becomes a "
        "constraint (mapping/filter/closure_verification.py, odometry_refuted; None = off, the paper)"
    )
    heading_sigma0_deg: float | None = Field(
        None, gt=0.0, description="degrees; a converged region match whose heading differs from the registered "
        "odometry chain's between its two nodes by more than heading_bound_sigmas x (this + "
        "heading_drift_deg_per_sqrt_m x sqrt(chain path, m)) is refused before it becomes a constraint "
        "(mapping/filter/heading_check.py; None = off, the paper)"
    )
    heading_drift_deg_per_sqrt_m: float = Field(
        1.5, ge=0.0, description="degrees per sqrt(metre); the registered chain's heading drift in the heading test"
    )
    heading_bound_sigmas: float = Field(3.0, gt=0.0, description="sigmas of the heading test's bound")
    pcm_pair_nodes: int | None = Field(
        None, ge=1, description="PCM (pcm_chi2 set) over short chain stretches only: a closure is tested against "
        "the odometry alone only when its two nodes are at most this many nodes apart, and two closures are compared "
        "only when their ends lie within this many nodes of each other on both sides (other pairs count as "
        "consistent); mapping/filter/local_pcm.py; None = every pair and every closure's own cycle (PCM as is)"
    )
    readmit_revisit_nodes: int | None = Field(
        None, ge=1, description="PCM (pcm_chi2 set) per revisit over every closure seen so far: closures whose ends "
        "lie within this many nodes of each other on both sides are one revisit, and each revisit keeps the closures "
        "common to all maximum cliques of its consistency graph among the pose graph's closures and those PCM took "
        "out before, so a refused closure re-enters (with its region edge) when later ones agree with it and a kept "
        "one leaves when it loses (mapping/filter/closure_readmission.py; None = a refuted closure is gone for good)"
    )
    readmit_quorum: int = Field(
        1, ge=1, description="with readmit_revisit_nodes: a revisit holding a closure whose two nodes are more than "
        "readmit_revisit_nodes apart enters the pose graph only when at least this many of its closures agree "
        "(1 = as soon as it has one)"
    )
    readmit_shared: bool = Field(
        False, description="with readmit_revisit_nodes: each revisit votes over the closures any particle's pose graph "
        "held (the scan matches are shared evidence), and a particle takes a kept one it never matched into its graph "
        "with its region edge (mapping/filter/closures.py; False = each particle votes over its own closures)"
    )
    finish_graph_chi2: float | None = Field(
        None, gt=0.0, description="in the finish round, a converged region match whose asserted pose has squared "
        "Mahalanobis distance above this from the particle's estimate of its two nodes (under their relative "
        "covariance in the particle's pose graph before the round plus the match's) is refused before it becomes a "
        "constraint or a region edge (mapping/filter/finish_consistency.py; None = off, the paper)"
    )
    spatial_ambiguity_nodes: int | None = Field(
        None, ge=1, description="a converged match of a spatial-prior proposal (not place recognition's) between "
        "two nodes at least this many nodes apart must pass the submaps' ambiguity test: its second correlative "
        "peak (beyond ambiguity_radius, within the match's window up to 2 m) below ambiguity_ratio of the first, "
        "else it is refused before it becomes a constraint, a region edge or a revisit term; a corridor fits itself "
        "shifted along its axis (mapping/filter/spatial_ambiguity.py; None = off, the paper)"
    )
    share_agreeing_chi2: float | None = Field(
        None, gt=0.0, description="after each node's steps (not in the finish round), a closure some particle accepted "
        "in the step spanning at least weights.revisit_min_gap nodes joins the pose graph (with its region edge) of "
        "every particle holding no closure of that node pair whose estimate already agrees with the asserted pose: "
        "squared Mahalanobis distance under the match's covariance alone at most this (mapping/filter/"
        "closure_sharing.py; None = off, the paper: each particle keeps only the edges it drew)"
    )
    share_proposals_chi2: float | None = Field(
        None, gt=0.0, description="after each node's steps and after the finish round's proposal rounds, a closure "
        "some particle accepted in the step spanning at least weights.revisit_min_gap nodes is proposed to every "
        "particle holding no closure of that node pair, whose two regions are neither one nor neighbours and whose "
        "estimate agrees with the asserted pose (squared Mahalanobis distance under the match's covariance alone at "
        "most this); that particle verifies it in a round of its own (its own scan match and checks, constraint, "
        "region edge and merge test; mapping/filter/shared_proposals.py; None = off, the paper)"
    )


class MergeConfig(_Section):
    """Algorithm 1 step 1c, region merges (ICRA 2014 §IV-A.3): a new region merges with a connected one when the
    smaller one's observations are explained by the larger (``mapping/filter/merge.py``)."""

    overlap: float = Field(
        0.5, ge=0.0, le=1.0, description="merge when this share of the smaller region's laser points lies within "
        "radius of the larger region's points after the accepted alignment (docs/semantic-graph.md)"
    )
    radius: float = Field(0.25, gt=0.0, description="metres; see overlap")
    adjacent_overlap: float | None = Field(
        0.6, ge=0.0, le=1.0, description="also merge-test regions already adjacent to a new region, with this "
        "stricter share; None = only regions just connected by an accepted edge"
    )
    adjacent_similarity: float = Field(
        0.5, ge=0.0, le=1.0, description="an adjacent region is merge-tested only when the mean bisection similarity "
        "of the two regions' nodes reaches this (a room and the corridor outside its door do not)"
    )
    edge_similarity: float | None = Field(
        0.3, ge=0.0, le=1.0, description="a region just connected by an accepted edge is merge-tested only when "
        "the mean bisection similarity of the two regions' nodes at the edge reaches this (None = always tested)"
    )
    door_refusal: bool = Field(
        False, description="refuse to merge two regions whose consecutive nodes meet only through doorways "
        "(doorways.width); docs/semantic-graph.md"
    )
    colocation: float | None = Field(
        None, ge=0.0, le=1.0, description="beyond the paper: a merge also needs this share of the smaller region's "
        "nodes within colocation_radius of a node of the larger (the particle's estimate; mapping/filter/merge.py "
        "colocated_share): two visits of one place stand in the same places, two rooms that see into each other "
        "do not; None = off (the paper)"
    )
    colocation_radius: float = Field(1.0, gt=0.0, description="metres; see colocation")
    uniform_hall: float | None = Field(
        0.5, ge=0.0, le=1.0, description="beyond the paper: at the end of the tour, two regions merge when the "
        "path crosses between them only where it is as wide on both sides (doorways section, Passages.uniformity "
        "within regions.uniform_ratio: a hall cut in two), or when both run along a hall of one width "
        "(Passages.hall_width) and the path crosses between them through no narrowing (round a corner) or this "
        "share of the smaller region's nodes lies within uniform_hall_radius of the larger's (two visits of one "
        "stretch of hall, whose scan match is degenerate along it); mapping/filter/merge.py merge_halls; on by "
        "default (0.5: as good or better at every seed of the varied test bed, the real Freiburg logs unchanged); "
        "None = off (the paper)"
    )
    uniform_hall_radius: float = Field(1.0, gt=0.0, description="metres; see uniform_hall")
    uniform_hall_share: float = Field(
        0.6, gt=0.0, le=1.0, description="share of a region's path stretches within regions.uniform_ratio of its "
        "median passage for it to run along a hall (uniform_hall)"
    )
    uniform_hall_stretches: int = Field(
        4, ge=1, description="a region with fewer finite path stretches than this is no hall (uniform_hall)"
    )
    covisible_space: float | None = Field(
        None, gt=0.0, description="beyond the paper: at the end of the tour (after uniform_hall, before "
        "regions.peek_regions), two regions the path goes between merge when the mean similarity of their node pairs "
        "(the bisection's) is at least this times the mean within the less coherent of the two (pieces of one walled "
        "space that eq. 6 cut inside a furnished room; a room and its corridor see each other only through the "
        "door); highest first, repeated; mapping/filter/covisible_merge.py; None = off (the paper)"
    )
    uniform_hall_rooms: bool = Field(
        False, description="with uniform_hall, first the rooms the robot entered from a hall region through a doorway "
        "and left by the same one (Passages.excursions; regions.min_nodes to regions.excursion_max_nodes nodes, "
        "regions.excursion_door_distance) become regions of their own when the rest of the region then merges with another piece of hall "
        "(the uniform_hall test): eq. 6's draws may all have refused the door cut; mapping/filter/merge.py "
        "_split_rooms; False = the hall merge alone"
    )
    label_overlap: float | None = Field(
        None, ge=0.0, le=1.0, description="beyond the paper: a step-1c merge (accepted_edge / adjacent) is refused "
        "when one of the two regions holds a heard label (its label message into C_r spans >= 8x, "
        "region_extent.HEARD_LABEL_RATIO; any place label) and the Bhattacharyya coefficient of the two regions' "
        "category beliefs is below this (a label must not spread onto a neighbour the appearance calls something "
        "else); mapping/filter/label_merge.py; None = off (the paper)"
    )
    edge_covisible: float | None = Field(
        None, ge=0.0, description="beyond the paper: a step-1c merge (accepted_edge / adjacent) also needs the "
        "co-visible share of the two regions' nodes (covisible_space's c: mean bisection similarity across them over "
        "the mean within the less coherent one) to be at least this (a room whose points a corridor's cloud explains "
        "through its door is not merged into the corridor); regions of one node are not gated; "
        "mapping/filter/merge_covisibility.py; None = off (the paper)"
    )
    hallway_gap: float | None = Field(
        None, gt=0.0, le=1.0, description="beyond the paper: a step-1c merge (accepted_edge / adjacent) of two regions "
        "of at least two nodes each is refused when their P(C_r = hallway) differ by at least this (an office whose "
        "points a corridor's cloud explains through its door is not merged into the corridor the laser reads as a "
        "hallway); mapping/filter/hallway_merge.py; None = off (the paper)"
    )
    hallway_gap_covisible: float | None = Field(
        None, ge=0.0, description="beyond the paper: with hallway_gap set, its refusal also needs the geometry to "
        "disagree: the co-visible share of the two regions' nodes (edge_covisible's c) below this (a piece of "
        "corridor the laser reads as room still merges with the corridor it sees along); a priori 0.12, eq. 6's "
        "P = 1/2 share at regions.alpha = 100; mapping/filter/hallway_merge.py; None = the hallway gap alone"
    )
    hallway_gap_places: bool = Field(
        False, description="beyond the paper: with hallway_gap and hallway_gap_covisible, the region of lower "
        "P(hallway) is judged per side of its best normalised cut (a stretch of corridor and an office, or two offices, "
        "in one region: a blended belief, an inflated share): the merge is refused when a side's own P(hallway) is "
        "hallway_gap from the other region's and the side's co-visible share with it is below hallway_gap_covisible; "
        "mapping/filter/hallway_merge.py place_refused; False = the whole regions"
    )


class RobustBackendConfig(_Section):
    """Algorithm 1 step 2, the metric update made robust (beyond the paper's iSAM2 with a Huber kernel): after a
    round added closures, the particle's whole pose graph is re-solved with graduated non-convexity
    (``mapping/filter/robust_backend.py``)."""

    method: Literal["none", "gnc"] = Field(
        "none", description="gnc: solve the particle's whole pose graph with graduated non-convexity (gtsam "
        "GncOptimizer, truncated least squares, odometry known inliers) when a closure's squared error exceeds "
        "chi2; closures it rejects leave the pose graph and their region edge (none = iSAM2 with the Huber kernel "
        "only)"
    )
    chi2: float = Field(
        16.3, gt=0.0, description="the truncated-least-squares inlier bound on a closure's squared Mahalanobis "
        "error (chi-square, 3 dof: 16.3 is the 99.9 % quantile)"
    )
    likelihood_scale: float = Field(
        1.0, ge=0.0, description="each closure of a round adds scale x -(min(r, chi2) - 3)/2 to the particle's "
        "log-weight, r its squared residual under the re-solved graph (a rejected one the bound), so a particle "
        "that accepted an inconsistent closure loses weight (0 = the laser likelihood only, the paper)"
    )
    odometry_sigma_scale: float | None = Field(
        None, gt=0.0, description="the GNC solve's odometry factors get the motion model's sigmas "
        "(PoseGraphConfig odom_*) times this instead of the registered edges' scan-match information, which is "
        "over-confident over a long loop (None = the pose graph's own odometry factors)"
    )


class WeightConfig(_Section):
    """Algorithm 1 step 4, the particle weight (§IV-D as Walter et al. 2013): laser likelihood of the new scan
    under the particle's map."""

    sigma: float = Field(0.1, gt=0.0, description="metres; likelihood-field std of a beam endpoint")
    z_hit: float = Field(0.9, gt=0.0, le=1.0, description="mixture weight of the Gaussian hit term")
    max_distance: float = Field(1.0, gt=0.0, description="metres; distances are clipped here (unexplained beam)")
    beams: int = Field(60, ge=1, description="beams of the new scan evaluated (evenly subsampled)")
    map_nodes: int = Field(8, ge=1, description="nearest earlier nodes whose scans form the map the new scan is scored on")
    map_radius: float = Field(5.0, gt=0.0, description="metres; only nodes this close to the new node's estimate count")
    exclude_recent: int = Field(
        5, ge=0, description="the newest nodes are left out of the map: they explain every scan equally in all "
        "particles, so only revisited places separate the particles"
    )
    temperature: float = Field(
        0.1, gt=0.0, le=1.0, description="log-likelihood scale; beams are not independent, so the full product "
        "would collapse every filter to one particle (a standard tempering, documented)"
    )
    finish_rescore: bool = Field(
        False, description="at the end of the stream, after the finish round's proposals (edges.finish_proposals), "
        "each particle's weight gains the change of its whole map's laser likelihood (every node's scan rescored "
        "at the particle's estimates before and after the round, the map rule above): closures the finish round "
        "accepts otherwise never reach the weight, and particles of one lineage tie for the ML pick "
        "(mapping/filter/weights.py, rescore_after_finish); off (the paper's per-node weight only): with the "
        "consecutive options it fixes FR079 s2 and ACES s1 but is worse at Intel s2 and on the defaults' FR079 s1 "
        "(benchmarks/results/notes/issue18-loops.md)"
    )
    revisit_closures: bool = Field(
        False, description="after each node's weights (and the finish round), every distinct closure (a, b) some "
        "particle accepted in the step, spanning at least revisit_min_gap nodes, adds to every particle's weight the "
        "tempered likelihood of node b's scan against the revisited place's scans (nodes a ± map_nodes // 2) at "
        "that particle's estimates: a particle that closed the loop consistently scores the revisit, one that did "
        "not sees the old place misplaced (mapping/filter/revisit_weight.py; beyond the paper's map rule); a look-alike "
        "that lines its scans up scores as a true loop does (measured in benchmarks/results/notes/issue18-loops.md)"
    )
    revisit_min_gap: int = Field(
        30, ge=1, description="nodes: weights.revisit_closures scores only closures spanning at least this many "
        "nodes, and the revisited place keeps no node this close to the closure's later node"
    )
    revisit_agreeing_chi2: float | None = Field(
        None, gt=0.0, description="with revisit_closures: a particle whose estimate agrees with an asserted pose of "
        "the step's long closure (squared Mahalanobis distance under the match's covariance alone at most this) "
        "scores the better of its own revisit term and the term with the closure's later node where that match "
        "places it, holder or not; the maps are not changed (mapping/filter/revisit_agreement.py; None = off: "
        "every particle scores its own estimate)"
    )


class SemanticsConfig(_Section):
    """Algorithm 1 step 3, the semantic layer (ICRA 2014 §IV-C, Fig. 4): model file and built-in scene
    classifiers (docs/semantic-layer.md)."""

    layer: Literal["factor_graph", "uniform"] = Field("factor_graph", description="uniform = no semantic evidence")
    model: str | None = Field(None, description="semantic model JSON; None = mapping/data/semantic_model.json")
    laser_classifier: str | None = Field(
        "builtin", description="'builtin' = the shipped model nearest the scan's field of view (mapping/data/"
        "laser_classifier*.json: 180°, 270°, 360°), a model path (every scan), or None = off; "
        "a tour's laser appearance events replace it (tour-log contract)"
    )
    camera_classifier: str | None = Field(
        "builtin", description="'builtin' = mapping/data/camera_classifier.json (trained on simulated buildings, "
        "docs/models/camera-classifier.md), a model JSON from `semmap train-camera`, or None = off; a tour's camera "
        "appearance events replace it"
    )
    image_dir: str | None = Field(
        None, description="folder an image event's file is looked up in when it is not a file beside the log "
        "(the server sets its blob folder: posted images are named by blob)"
    )
    appearance_correlation: float = Field(
        0.94, ge=0.0, le=1.0, description="τ: a node's appearance is its region's shared appearance A_r with "
        "probability τ, else an outlier (0 with 'category' outliers = Fig. 4's independent a_n); the default is "
        "fitted (docs/semantic-layer.md)"
    )
    appearance_outliers: Literal["category", "marginal"] = Field(
        "marginal", description="a node not sharing A_r draws its appearance from the category-independent marginal "
        "(marginal: a node of another place; fits the map regions better) or from P(a | C) (category)"
    )
    laser_model_confusion: bool = Field(
        False, description="the built-in 270° / 360° laser models' outputs go through their own confusion tables "
        "(mapping/data/laser_confusion_fov*.json) instead of the semantic model's confusion.laser (the 180° "
        "model's); off: not at least as good on every varied-test-bed fov270 tour "
        "(benchmarks/results/varied_tours_fov_confusion_after.md)"
    )
    appearance_smoothing: float = Field(
        0.0, ge=0.0, le=1.0, description="ε: P(a | C) ← (1 − ε) P(a | C) + ε / |A| (additive smoothing of the "
        "category→appearance table, a deviation from ICRA 2014 §IV-C.1: the table fit on simulated floors says "
        "an office is never an open area, so a region's appearance outvotes the room's own label in other "
        "buildings; mapping/semantics/appearance_smoothing.py); 0 = the table as fitted (off)"
    )
    labelled_appearance_ratio: float | None = Field(
        None, gt=1.0, description="R: in a region whose label factors say at least R× for one category over "
        "another (a directly heard label: ρ 0.8 ≈ 16×), the region's appearance factor says at most R× between "
        "room categories (its ratios clipped, the hallway's kept; a deviation from ICRA 2014 §IV-C: the appearance "
        "table fit on simulated floors outvotes the room's own label in other buildings; docs/semantic-layer.md); "
        "regions without such labels, hence maps without language, are unchanged; None = the paper's factor (off)"
    )
    category_prior: Literal["uniform", "fitted"] = Field(
        "uniform", description="P(C_r) of every region: uniform (ICRA 2014 Fig. 4 has no prior factor on C_r; "
        "off) or fitted = the semantic model's `fitted_category_prior` (room-category frequencies of its training "
        "floors, benchmarks/mapping/fit_semantic_model.py; docs/semantic-layer.md)"
    )
    region_extent_cue: str | None = Field(
        None, description="P(s_r | C_r) of each region's median free-space extent (its nodes' scan fan area, "
        "m²) as one more factor on C_r (a deviation from ICRA 2014 Fig. 4: room size tells an office from a "
        "conference room, lounge or lab where the appearance classes cannot; mapping/semantics/region_extent.py, "
        "docs/semantic-layer.md): 'builtin' = mapping/data/region_extent_cue.json (fitted on generated floors "
        "200-205, benchmarks/mapping/fit_region_extent_cue.py), a table path, or None = off"
    )
    region_extent_max_ratio: float = Field(
        4.0, ge=1.0, description="the region extent cue says at most this many times between two categories (its "
        "table's ratios clipped): below one directly heard label (ρ 0.8 ≈ 16×), so it never outweighs one"
    )
    region_extent_label_ratio: float = Field(
        8.0, ge=1.0, description="a region whose label factors say at least this many times between two categories "
        "holds a heard label and gets no region extent cue (8: one heard 'this is the office' at ρ 0.8 ≈ 16× does, "
        "an allocentric clause at ρ 0.3 ≈ 4× does not; 1: every region with a label factor)"
    )
    appearance_region_correlation: float | None = Field(
        None, gt=0.0, le=1.0, description="ρ: the classifier outputs of one region's N nodes are correlated (the "
        "same room seen again, its furniture misread the same way), so their summed appearance messages into "
        "(C_r, A_r) are tempered by 1 / (1 + (N − 1) ρ), N_eff = N / (1 + (N − 1) ρ) ≤ 1/ρ independent looks (a "
        "deviation from ICRA 2014 Fig. 4, whose a_n — l_n factors are independent given A_r; "
        "mapping/semantics/factor_graph.py, docs/semantic-layer.md \"Correlated node appearance\"); None = the "
        "paper's product (off)"
    )
    appearance_correlation_length: float | None = Field(
        None, gt=0.0, description="ℓ (m): with appearance_region_correlation ρ, two nodes' classifier outputs are "
        "correlated by ρ exp(−d / ℓ) of their distance d (odometry positions) instead of ρ across the whole region, "
        "and each node's appearance message is weighted by 1 / (1 + ρ Σ_j exp(−d_nj / ℓ)): one room's scans count "
        "as ≤ 1/ρ looks, the rooms of an under-segmented region add up (a deviation from ICRA 2014 Fig. 4; "
        "mapping/semantics/appearance_decay.py, docs/semantic-layer.md \"Correlation that decays with distance\"); "
        "None = one ρ per region (off)"
    )
    unheard_category_prior: bool = Field(
        False, description="every region without a heard label (the region extent cue's rule: no place label, region "
        "labels spanning less than region_extent_label_ratio) takes the semantic model's fitted_category_prior as "
        "P(C_r); a region the narration named keeps the uniform prior, so a label naming a rare category is not "
        "fought (a deviation from ICRA 2014 Fig. 4, which has no prior factor; mapping/semantics/factor_graph.py, "
        "docs/semantic-layer.md \"Category prior of unnamed regions\"); False = the paper's uniform P(C_r) (off)"
    )
    labelled_hallway_looks: float | None = Field(
        None, gt=0.0, description="K: with labelled_appearance_ratio R, the bound clips the hallway's appearance "
        "entry too in a labelled region whose appearance counts as at most K independent looks (N_eff of the "
        "correlation options: one room's nodes, not a corridor's with a room's node in it), so a room the "
        "classifiers read as a corridor keeps its heard label (a deviation from ICRA 2014 §IV-C; "
        "mapping/semantics/hallway_bound.py, docs/semantic-layer.md); None = the hallway never bounded (off)"
    )
    laser_confusion_held_out: bool = Field(
        False, description="the semantic model's confusion.laser (the 180° laser model's P(l | a), measured on the "
        "ten held-out ipa maps, six of them the varied test bed's scored buildings) is replaced by the same model's "
        "table measured on TABLE_MAPS only (mapping/data/laser_confusion_fov180.json: held-out maps no varied-bed "
        "tour scores), so nothing in the appearance factor is measured on a scored building; off: the shipped table"
    )


#: γ per relation fitted on held-out simulated tours 100-111 (benchmarks/results/fit_relation_sharpness.json):
#: robot-frame relations sharper than the hand-set models, map-frame ones flatter (their referent or landmark is
#: often not a map region, docs/language.md). "down" keeps 1: its fit (γ = 8, the grid's edge) rests on 6
#: utterances and would halve what an unambiguous "down the hall" gives its one room (score 0.9 → 0.43).
FITTED_RELATION_SHARPNESS = {"across_from": 0.25, "at_end_of": 0.25, "behind": 4.0, "between": 0.25,
                             "in_front_of": 2.0, "left_of": 1.5, "near": 0.25, "next_to": 1.5, "past": 0.5,
                             "right_of": 1.0}


class LanguageConfig(_Section):
    """Algorithm 1 step 3, language: narration grounding (ICRA 2014 §IV-C.2, §V-E; docs/language.md). Values the
    paper leaves open say why."""

    enabled: bool = Field(True, description="ground utterances; False = `semmap map --no-language` (ablation)")
    egocentric_correspondence: float = Field(0.8, ge=0.0, le=1.0, description="P(Φ=1) on the current region (paper)")
    allocentric_correspondence: float = Field(
        0.8, ge=0.0, le=1.0, description="P(Φ=1) ceiling of one referent region (paper: unstated; the egocentric value)"
    )
    unmapped_mass: float = Field(
        0.25, ge=0.0, description="relation mass kept for a referent not (yet) in the map, against Σ of candidates"
    )
    landmark_keep: float = Field(0.3, gt=0.0, le=1.0, description="landmarks with weight below this × the best are pruned")
    max_landmarks: int = Field(5, ge=1, description="landmark regions kept per landmark phrase")
    max_figures: int = Field(
        10, ge=1, description="referent regions that receive a label factor per clause (pruning of the exact grounding)"
    )
    min_correspondence: float = Field(0.02, ge=0.0, le=1.0, description="smaller P(Φ=1) are not attached")
    abstain_below: float = Field(
        0.25, ge=0.0, le=1.0, description="an allocentric clause whose likeliest referent has P(Φ=1) (its probability "
        "given the competitors' labels) below this attaches nothing (skipped 'ambiguous'); 0 = never abstain (not in the paper; docs/language.md)"
    )
    egocentric_place: bool = Field(
        False, description="an egocentric label is about the place of the node where it was said: informative for "
        "its region only when that node shares the region's appearance (FactorGraphSemantics.observe_place_label; "
        "docs/semantic-layer.md)"
    )
    relation_sharpness: dict[str, float] = Field(
        default_factory=lambda: dict(FITTED_RELATION_SHARPNESS), description="γ per canonical relation: "
        "p(rel | figure, landmark) = score^γ (1 when absent); the default is FITTED_RELATION_SHARPNESS "
        "(docs/language.md)"
    )
    referent_salience: float | None = Field(
        None, gt=0.0, description="metres σ: a guide describes places near them, so the referent prior is "
        "Φ(R_f) · exp(−(d_f/σ)²), d_f the distance from the robot to R_f's centroid (None: off; docs/language.md "
        "gives the fitted σ and why it is off)"
    )
    relation_floor: dict[str, float] = Field(
        default_factory=dict, description="ε per canonical relation: p(rel | ·) = ε + (1 − ε) score^γ, the chance the "
        "relation model is wrong about a region (0 when absent); fitted with relation_sharpness"
    )
    unmapped_landmark_mass: float = Field(
        0.0, ge=0.0, description="prior weight (in regions) of 'the landmark is a place not in the map'; the clause's "
        "referent masses are scaled by P(landmark mapped | word) (not in the paper; docs/language.md)"
    )
    radius: float = Field(30.0, gt=0.0, description="metres; regions farther from the robot are not candidates")
    reground: bool = Field(
        True, description="re-ground earlier allocentric utterances at each new one (regions seen since count)"
    )
    reground_window: int = Field(5, ge=0, description="how many of the latest allocentric utterances are re-grounded")
    referent_mass: Literal["normalised", "independent"] = Field(
        "normalised", description="normalised: the referents of one clause share P(Φ=1) (one region is meant); "
        "independent: each candidate keeps ρ·Φ(R_f) (ambiguous clauses label every fitting region)"
    )
    exclusive_referent: bool = Field(
        True, description="normalised mode: each candidate's P(Φ=1) is its exact marginal when one region is the "
        "referent, so competitors whose labels cannot explain the word (hallways for 'the kitchen') give way"
    )
    referent_prior: bool = Field(
        False, description="weight referent candidates by P(hear the figure word | region) before normalising "
        "(not in the paper; docs/language.md)"
    )
    utterance_pose: Literal["odometry", "node"] = Field(
        "odometry", description="where the robot was when the words were said: odometry = the latest node's "
        "estimate composed with the odometry travelled since (the robot pose at utterance time); node = "
        "the latest node's pose (docs/language.md)"
    )
    adjacency: Literal["graph", "walked"] = Field(
        "graph", description="what 'next to' and 'through' count as adjacent: graph = every region edge (walked "
        "transitions and accepted scan-match edges, the paper's region graph); walked = only regions the robot "
        "walked from one into the other (loop-closure edges join revisits of one place, not neighbours)"
    )
    weigh_particles: bool = Field(
        False, description="an egocentric label also weighs each particle by its predictive likelihood "
        "p(λ | the particle's map so far) = Σ_Λ P(Λ_Rc) (ρ P(λ | Λ) + (1 − ρ)/L) (beyond the paper: its §VI names "
        "laser-only weights as what discards good segmentations; docs/language.md)"
    )
    # Not in model_dump (so not in a map's provenance): both values give the same map bit for bit.
    dedupe_grounding: bool = Field(
        True, exclude=True, description="ground each group of identical particles once and replay its label factors "
        "on the others (same factors and groundings bit for bit); False grounds every particle on its own, so "
        "grounding events (mapping.trace) come for every particle"
    )
    egocentric_lag_m: float = Field(
        3.0, ge=0.0, description="metres of path back from where an egocentric utterance was said within which a place "
        "just left (another region or another kind of place by its nodes' classifier outputs) may be its referent, "
        "weighed by how well each fits the word; 3 is a lag of about 2-4 s at walking speed; 0 = the current region "
        "only, the paper (docs/language.md, 'Said after leaving')"
    )
    egocentric_lag_prior: float = Field(
        0.5, gt=0.0, lt=1.0, description="prior probability that an egocentric utterance with a better-fitting place "
        "left within egocentric_lag_m is about that place rather than the current one (issue 19; docs/language.md)"
    )
    candidate_regions: bool = Field(
        False, description="free space the laser saw beyond a doorway that no node's region covers (a room seen "
        "through its door, never entered) is a candidate referent of allocentric clauses, sharing the clause's mass "
        "with the mapped regions and 'not mapped' (mapping/candidate_regions.py; not in the paper; docs/language.md)"
    )
    candidate_landmarks: bool = Field(
        False, description="the candidate regions (rooms seen through a door, never entered; the free space of "
        "candidate_regions) are landmark candidates of allocentric clauses beside the mapped regions, weighed by "
        "P(hear the landmark word | a place whose appearance is a room, grounding.room_fit); referents stay mapped "
        "regions unless candidate_regions is on too (mapping/candidate_regions.py; not in the paper; docs/language.md)"
    )
    candidate_resolution: float = Field(0.2, gt=0.0, description="metres; cell of the candidate regions' free-space grid")
    candidate_min_area: float = Field(
        3.0, ge=0.0, description="m²; smaller free pieces beyond a doorway are no candidate region (wall gaps, specks)"
    )
    candidate_max_range: float = Field(
        12.0, gt=0.0, description="metres of each beam that the candidate regions' free-space grid uses"
    )
    candidate_lattice: float = Field(
        1.0, gt=0.0, description="metres; a candidate's free cells are pooled on this lattice into the points the "
        "relation models measure (a visit's nodes are 1 m apart)"
    )
    contradicted_below: float = Field(
        0.0, ge=0.0, le=1.0, description="an allocentric referent candidate whose own label belief speaks against "
        "the word (P(hear it | Λ) below chance) and whose probability of being the referent given every candidate's "
        "belief, its own too, is below this gets no label factor; 0 = off, the paper (mapping/language/support.py; "
        "docs/language.md)"
    )
    candidate_separate: bool = Field(
        False, description="with candidate_regions: the mapped regions are grounded as without candidates (their "
        "factors unchanged) and a clause's mass on candidate regions goes to the candidates' own beliefs only "
        "(the exported map's candidate_regions); off = candidates share the clause's mass with the mapped regions "
        "(docs/language.md, 'Candidate regions')"
    )
    posterior_support: bool = Field(
        False, description="an allocentric referent candidate keeps its label factor only when its probability of "
        "being the referent given every candidate's belief, its own too, reaches abstain_below, and the clause "
        "abstains only when no candidate does; off = abstain when the best P(Φ=1) (own belief excluded) is below "
        "abstain_below, else attach every candidate (mapping/language/support.py; not in the paper; docs/language.md)"
    )
    egocentric_visit_m: float = Field(
        0.0, ge=0.0, description="metres of path both ways from where an egocentric utterance was said: the "
        "consecutive nodes the classifier calls the same kind of place are the visit it names, and each region "
        "holding some of them gets rho times its share (one factor of rho when they share a region, the paper); "
        "egocentric utterances are grounded again on the final map; 0 = off, the paper (mapping/language/visit.py; "
        "docs/language.md)"
    )
    abstain_keep_lead: float | None = Field(
        None, ge=1.0, description="an allocentric clause that abstain_below would skip still attaches its likeliest "
        "mapped candidate alone (its P(Φ=1) unchanged) when that P(Φ=1) is at least this many times every other "
        "candidate's; None = off, the clause abstains (not in the paper; docs/language.md)"
    )
    landmark_proximity: float | None = Field(
        None, gt=0.0, description="metres σ: a guide names landmarks near them, so an allocentric clause's landmark "
        "weight is w(R_l) · exp(−(d_l/σ)²), d_l the distance from the robot at the utterance to R_l's nearest node, "
        "before the landmarks are pruned; None = off, the paper's w(R_l) (not in the paper; docs/language.md)"
    )


class OccupancyConfig(_Section):
    """The occupancy grid written by ``semmap map --grid`` and drawn by the service (``mapping/map_export.py``).
    An output only: it does not change the map, so it is left out of the map's provenance."""

    no_return_clear_m: float = Field(
        0.0, ge=0.0, description="metres of free space cleared along a beam without a return (no return, out of "
        "[range_min, range_max), or exactly range_max, the drivers' 'nothing within range'); 0 = no information. "
        "Clearing to the maximum range draws a star-burst as large as the sensor's reach"
    )


class DistributedConfig(_Section):
    """Scale-out on Dask distributed (docs/scale-out.md): batch mapping and blocked community graphs."""

    scheduler: str | None = Field(
        None, description="address of an existing Dask scheduler (tcp://host:8786); None = a LocalCluster here"
    )
    workers: int = Field(2, ge=1, description="worker processes of the LocalCluster (ignored with a scheduler)")
    threads_per_worker: int = Field(
        1, ge=1, description="1: the mapper is CPU-bound Python/numpy, processes (not threads) give parallelism"
    )
    memory_limit: str = Field("4GiB", description="per LocalCluster worker; Dask pauses/restarts a worker above it")


class SemmapConfig(_Section):
    """All sections together: what ``semmap map`` and a server session run with."""

    # Algorithm 1, in the order it runs: for each particle ...
    particles: ParticleConfig = ParticleConfig()
    # 1. the proposal: the new node and its odometry edge (registered by scan matching)
    nodes: NodeConfig = NodeConfig()
    scan_match: ScanMatchConfig = ScanMatchConfig()
    # 1a. region allocation (eq. 6), with the doorway evidence it (and 1c) reads
    regions: RegionConfig = RegionConfig()
    doorways: DoorwayConfig = DoorwayConfig()
    # 1b. edge proposals (eq. 7-11) and by appearance, each checked by a region match, then closure verification
    edges: EdgeProposalConfig = EdgeProposalConfig()
    place_recognition: PlaceRecognitionConfig = PlaceRecognitionConfig()
    search_window: SearchWindowConfig = SearchWindowConfig()
    region_match: RegionMatchConfig = RegionMatchConfig()
    closures: ClosureConfig = ClosureConfig()
    # 1c. merges
    merge: MergeConfig = MergeConfig()
    # 2. the metric update (eq. 12)
    pose_graph: PoseGraphConfig = PoseGraphConfig()
    robust_backend: RobustBackendConfig = RobustBackendConfig()
    # 3. the semantic layer: appearance and language
    semantics: SemanticsConfig = SemanticsConfig()
    language: LanguageConfig = LanguageConfig()
    # 4. the particle weight (normalise and resample: particles)
    weights: WeightConfig = WeightConfig()
    # Around the mapper: the simulator, the metrics, the city pipeline, scale-out, outputs.
    simulation: SimulationConfig = SimulationConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    urban: UrbanConfig = UrbanConfig()
    distributed: DistributedConfig = DistributedConfig()
    occupancy: OccupancyConfig = OccupancyConfig()

    @model_validator(mode="before")
    @classmethod
    def _accept_old_keys(cls, data: Any) -> Any:
        """The keys of the layout before the regrouping, moved to their sections (:mod:`mapping.config_legacy`)."""
        return upgrade_legacy_keys(data) if isinstance(data, Mapping) else data

    def with_overrides(self, overrides: Mapping[str, Any]) -> SemmapConfig:
        """This configuration with ``{"SECTION.FIELD": value}`` overrides (``--set SECTION.FIELD=VALUE``; old keys
        such as ``topology.closure_pcm_chi2`` are accepted), validated."""
        given: dict[str, dict[str, Any]] = {}
        for key, value in overrides.items():
            section, _, name = key.partition(".")
            if not section or not name or "." in name:
                raise ValueError(f"{key}: expected SECTION.FIELD")
            given.setdefault(section, {})[name] = value
        data: dict[str, Any] = {name: getattr(self, name) for name in type(self).model_fields}
        for section, fields in upgrade_legacy_keys(given).items():
            if section not in data:
                raise ValueError(f"{section}: not a config section (docs/config.md)")
            data[section] = {**dict(data[section]), **fields}
        return type(self).model_validate(data)

    def for_run(self, *, particles: int, seed: int, language: bool = True, baseline: str | None = None,
                camera_model: str | None = None, image_dir: str | None = None) -> SemmapConfig:
        """This configuration with a run's own choices: what ``semmap map --particles N --seed S [--no-language]
        [--baseline B] [--camera-model M]`` and a server session built with the same values run with (one place
        for both). ``camera_model`` "none" turns the camera off, None keeps the configured one; ``image_dir`` is
        where ``image`` events' files are looked up."""
        update: dict[str, Any] = {
            "particles": self.particles.model_copy(update={"count": particles, "seed": seed}),
            "language": self.language.model_copy(update={"enabled": self.language.enabled and language}),
        }
        if baseline is not None:
            update["regions"] = self.regions.model_copy(update={"baseline": baseline})
        semantics: dict[str, Any] = {}
        if camera_model is not None:
            semantics["camera_classifier"] = None if camera_model.lower() == "none" else camera_model
        if image_dir is not None:
            semantics["image_dir"] = image_dir
        if semantics:
            update["semantics"] = self.semantics.model_copy(update=semantics)
        return self.model_copy(update=update)


def read_config_file(path: str | Path) -> dict[str, Any]:
    """A JSON or YAML config file's nested dict, not yet validated (:func:`load_config`,
    :func:`mapping.config_profiles.resolve_config`)."""
    p = Path(path)
    text = p.read_text()
    if p.suffix in {".yaml", ".yml"}:
        import yaml  # optional: only needed for YAML files

        return yaml.safe_load(text) or {}
    return json.loads(text)


def load_config(path: str | Path | None = None, **overrides: Any) -> SemmapConfig:
    """Defaults, then a JSON/YAML file, then keyword overrides of whole sections (a named profile first:
    :func:`mapping.config_profiles.resolve_config`)."""
    data: dict[str, Any] = read_config_file(path) if path is not None else {}
    data.update(overrides)
    return SemmapConfig.model_validate(data)
