"""The Rao-Blackwellized particle filter of ICRA 2014, one module per step of Algorithm 1.

The loop that calls the steps, in the paper's order, is :class:`mapping.semantic_graph.SemanticGraphMapper`.

==========================================  ==================================================================
Algorithm 1                                 module
==========================================  ==================================================================
P = {G, X, S, w} (eq. 3-4)                  :mod:`.particle`; G :mod:`.topology`; X :mod:`.pose_graph`
1. proposal: node into region, pose graph   :mod:`.proposal` (nodes: :mod:`.nodes`)
1a. region allocation (eq. 6)               :mod:`.regions`
1b. region edges: proposals (eq. 7-11)      :mod:`.edges` (appearance candidates: :mod:`.place_recognition`)
1b. region edges: scan-match verification   :mod:`.closures` (pairwise consistency: :mod:`.closure_verification`; submap tests: :mod:`.closure_submaps`)
1c. merge newly connected regions           :mod:`.merge`
2. the Gaussian over node poses (eq. 12)    :mod:`.metric`
3. semantic update                          :mod:`mapping.semantic_layer`, :mod:`mapping.semantics`
4. weights; normalise and resample          :mod:`.weights`
evidence shared by the particles            :mod:`.shared_evidence`: :mod:`.node_store`, :mod:`.similarity`,
                                            :mod:`.region_matching`, :mod:`.likelihood`
laser tools                                 :mod:`.scan_matching`, :mod:`.correlative_kernel`,
                                            :mod:`.match_workers`, :mod:`.covisibility`, :mod:`.laser_overlap`
==========================================  ==================================================================
"""
