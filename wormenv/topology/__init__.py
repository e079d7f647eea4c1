"""Topology of worm tangles: linking number, writhe, contact link and the tangle measures.

Arrays in, numbers out (supplement sec. 2.1, 3 and 4.1); nothing here knows the simulator.
Curves are (n, 3) polylines in any length unit (mm for worms); a scene is a list of them or one
(N, n, 3) array. Vertex 0 is the tail, the last vertex the head.
"""
from wormenv.topology.contact import (contact_link_matrix, minimum_distance, pair_distances,
                                      segment_distance_sq)
from wormenv.topology.knots import (KnotKymograph, KnottedArc, KnotType, knot_kymograph,
                                    knot_type, knotted_arc)
from wormenv.topology.linking import linking_matrix, linking_number, writhe
from wormenv.topology.passthrough import PASS_THROUGH_JUMP, pass_through_events
from wormenv.topology.primitive import PrimitivePaths, primitive_paths
from wormenv.topology.spacing import head_distances, tangle_spacing
from wormenv.topology.stats import (BatchTangleStats, TangleStats, batch_tangle_stats,
                                    default_radius, equilibrium_contact_link, tangle_stats)

__all__ = ["linking_number", "writhe", "linking_matrix", "contact_link_matrix",
           "minimum_distance", "pair_distances", "segment_distance_sq", "tangle_stats",
           "TangleStats", "default_radius", "tangle_spacing", "head_distances",
           "equilibrium_contact_link",
           "knot_type", "knotted_arc", "knot_kymograph", "KnotType", "KnottedArc",
           "KnotKymograph", "batch_tangle_stats", "BatchTangleStats", "primitive_paths",
           "PrimitivePaths", "pass_through_events", "PASS_THROUGH_JUMP"]
