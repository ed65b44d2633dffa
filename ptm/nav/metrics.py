"""Episode measures, defined once: success, SPL, soft SPL.

Success follows the paper (section 5.1: "navigate itself to within 0.5 meter of the goal location
under 90 seconds") and SPTM's evaluation code: the episode ends as a success as soon as the agent comes
within the radius of the goal, by Euclidean distance, inside the step budget. This differs from
habitat-lab, whose success needs the agent's own STOP action and measures geodesic distance. SPL and
soft SPL follow Anderson et al. (2018) as habitat-lab computes them, over the geodesic shortest path.
"""

from __future__ import annotations


def success(distance_m: float, radius_m: float) -> bool:
    """The agent is within `radius_m` (Euclidean) of the goal position."""
    return distance_m <= radius_m


def spl(succeeded: bool, shortest_m: float, travelled_m: float) -> float:
    """Success weighted by (shortest path length / max(travelled, shortest))."""
    return float(succeeded) * shortest_m / max(travelled_m, shortest_m, 1e-9)


def soft_spl(start_distance_m: float, final_distance_m: float, shortest_m: float, travelled_m: float) -> float:
    """Progress towards the goal (1 - final / start geodesic distance) weighted like SPL."""
    progress = max(0.0, 1.0 - final_distance_m / max(start_distance_m, 1e-9))
    return progress * shortest_m / max(travelled_m, shortest_m, 1e-9)
