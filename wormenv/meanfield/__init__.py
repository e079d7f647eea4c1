"""The mean-field theory of tangling (supplement sec. 2.3-2.4): cheap, and simulator-free.

- :mod:`~wormenv.meanfield.heads`     the dimensionless 2D head SDE of eq. 15
- :mod:`~wormenv.meanfield.rotation`  rotation-index moments, eq. 10
- :mod:`~wormenv.meanfield.winding`   winding about lattice obstacles, contact winding (eq. 12)
- :mod:`~wormenv.meanfield.tangling`  the tangling index (eq. 13) and the phase diagram
- :mod:`~wormenv.meanfield.gait`      alpha, lambda, v from tracked heads (sec. 2.4.3)
- :mod:`~wormenv.meanfield.plot`      the phase-diagram figure (Fig. 4C / S7)

Imports nothing from :mod:`wormenv.sim`.
"""
from wormenv.meanfield.gait import (GaitEstimate, Track, estimate_gait, estimate_track_gait,
                                    read_trackmate_csv, read_tracks, read_xy_csv)
from wormenv.meanfield.heads import HeadTrajectories, head_step, simulate_heads, turning_integral
from wormenv.meanfield.rotation import rotation_index_moment, rotation_index_moment_simulated
from wormenv.meanfield.tangling import (CRITICAL_TANGLING_INDEX, GAIT_POINTS, PhaseDiagram,
                                        TanglingIndex, default_time_step, phase_diagram,
                                        tangled_counts, tangling_index)
from wormenv.meanfield.winding import (WindingAccumulator, contact_winding,
                                       lattice_points_near, tangled_count, winding_numbers)

__all__ = [
    "CRITICAL_TANGLING_INDEX", "GAIT_POINTS", "GaitEstimate", "HeadTrajectories",
    "PhaseDiagram", "TanglingIndex", "Track", "WindingAccumulator", "contact_winding",
    "default_time_step", "estimate_gait", "estimate_track_gait", "head_step",
    "lattice_points_near", "phase_diagram", "read_trackmate_csv", "read_tracks",
    "read_xy_csv", "rotation_index_moment", "rotation_index_moment_simulated",
    "simulate_heads", "tangled_count", "tangled_counts", "tangling_index",
    "turning_integral", "winding_numbers",
]
