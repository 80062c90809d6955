"""Analysis of runs (MODEL.md sections 6-7): stripes, profiles, hexatic order, contacts and
the pair experiment. Objects are freud style: parameters at construction, ``compute(...)``
returns self, results are attributes. Everything works from a run directory's files
(``trajectory.gsd``) or from States in memory; see docs/analysis.md."""

from .contacts import Contacts, contact_pairs
from .averaging import block_average
from .frames import Frame, as_frame, periodic_pairs, read_trajectory, steady_frames
from .order import Hexatic, psi6_local
from .pair import PairTrajectory, pair_trajectories, pair_trajectory
from .profiles import Profiles, dominant_phase_shift, edge_interior_spin
from .stripes import Stripes, area_fraction_profile, steady_stripes, stripe_series, structure_factor

__all__ = [
    "Frame", "as_frame", "read_trajectory", "steady_frames", "block_average", "periodic_pairs",
    "Stripes", "stripe_series", "steady_stripes", "area_fraction_profile", "structure_factor",
    "Profiles", "dominant_phase_shift", "edge_interior_spin", "Hexatic", "psi6_local",
    "Contacts", "contact_pairs", "PairTrajectory", "pair_trajectory", "pair_trajectories",
]
