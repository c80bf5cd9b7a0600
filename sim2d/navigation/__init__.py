"""Navigation for the TurtleBot3: costmap, A*, DWA, frontiers, the navigator loop."""

from sim2d.navigation.astar import PlanOptions, PlanResult, cost_field, plan, plan_path
from sim2d.navigation.costmap import (
    FREE,
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    Costmap,
    inflation_cost,
)
from sim2d.navigation.dwa import DWAOptions, DWAPlanner, DWAResult
from sim2d.navigation.exploration import FrontierOptions, ScoredFrontier, score_frontiers
from sim2d.navigation.frontiers import Frontier, frontier_clusters, frontiers
from sim2d.navigation.navigator import (
    STATUSES,
    NavCommand,
    Navigator,
    NavigatorOptions,
    landmark_goal,
)

__all__ = [
    "PlanOptions",
    "PlanResult",
    "plan",
    "plan_path",
    "cost_field",
    "FREE",
    "INSCRIBED",
    "LETHAL",
    "NO_INFORMATION",
    "Costmap",
    "inflation_cost",
    "DWAOptions",
    "DWAPlanner",
    "DWAResult",
    "Frontier",
    "frontier_clusters",
    "frontiers",
    "FrontierOptions",
    "ScoredFrontier",
    "score_frontiers",
    "STATUSES",
    "NavCommand",
    "Navigator",
    "NavigatorOptions",
    "landmark_goal",
]
