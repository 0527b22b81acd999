"""`antipodal`'s open-hand check: the shared hand hulls (`sim.cloud_filter`, through
`methods.api`) with this method's own clearance and the depths it tries.

The parts are the simulator's collision meshes at full opening, in the ACRONYM hand frame
(origin at the hand base, +z approach, fingers along +-x); `collision_counts` counts the cloud
points inside them for each slide of the hand along its approach.
"""

from __future__ import annotations

import numpy as np

from grasp_bench.methods.api import GRASP_CENTER_Z, collision_counts, hand_hulls

__all__ = ["CLEARANCE_M", "DEPTHS_M", "hand_hulls", "collision_counts"]

CLEARANCE_M = 0.006
"""Growth of the hand's hulls (m): the cloud's spacing hides surface between its points. Chosen on
the `train` split: 2 mm gave 81.5 % SR and 4 mm 83.9 % (20 deg cone); 4 mm 87.1 %, 6 mm 88.8 %
(12 deg)."""

DEPTHS_M = GRASP_CENTER_Z + np.array([-0.02, -0.01, 0.0, 0.005])
"""Hand-frame heights z tried for the pair midpoint, deepest first (ACRONYM's centre: 0.10 m;
the fingertips reach 0.112 m)."""
