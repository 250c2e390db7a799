"""The planning model of the paper (section 2): timestamp segmentation, costs, metrics.

* :mod:`~gcs_planner.model.encoding`: population (n_agents, dim) <-> waypoints (n_agents, M, D+2, 3)
* :mod:`~gcs_planner.model.costs`: length, threat, flight characteristics, coordination, fitness
* :mod:`~gcs_planner.model.kernels`: the same costs as one fused numba kernel
* :mod:`~gcs_planner.model.metrics`: exact crossings, continuous conflicts, limit violations
* :mod:`~gcs_planner.model.polygons`: polygonal-prism zones and the operating area as flat arrays,
  their exact geometry (numpy; their numba twins are in :mod:`~gcs_planner.model.kernels`)
* :mod:`~gcs_planner.model.problem`: ``build_problem(scenario) -> Problem``
"""

from gcs_planner.model.costs import RAW_TERMS, TERMS
from gcs_planner.model.encoding import Encoding, build_encoding, common_timestamp_range
from gcs_planner.model.metrics import evaluate_metrics, pairwise_min_distance, segment_cylinder_hits
from gcs_planner.model.problem import Problem, build_problem

__all__ = [
    "RAW_TERMS", "TERMS", "Encoding", "Problem", "build_encoding", "build_problem",
    "common_timestamp_range", "evaluate_metrics", "pairwise_min_distance", "segment_cylinder_hits",
]
