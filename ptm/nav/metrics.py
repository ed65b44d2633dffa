"""Episode measures, defined once (habitat-lab's definitions): success, SPL, soft SPL."""

from __future__ import annotations


def success(final_distance_m: float, radius_m: float) -> bool:
    """The agent ended within `radius_m` (Euclidean) of the goal position."""
    return final_distance_m <= radius_m


def spl(succeeded: bool, shortest_m: float, travelled_m: float) -> float:
    """Success weighted by (shortest path length / max(travelled, shortest))."""
    return float(succeeded) * shortest_m / max(travelled_m, shortest_m, 1e-9)


def soft_spl(start_distance_m: float, final_distance_m: float, shortest_m: float, travelled_m: float) -> float:
    """Progress towards the goal (1 - final / start geodesic distance) weighted like SPL."""
    progress = max(0.0, 1.0 - final_distance_m / max(start_distance_m, 1e-9))
    return progress * shortest_m / max(travelled_m, shortest_m, 1e-9)
