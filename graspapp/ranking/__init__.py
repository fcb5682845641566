"""Ranking: score grasps (``score(cloud, grasps) -> GraspSet``), threshold, filter."""

from graspapp.ranking.filters import FilterReport, filter_grasps, level_first
from graspapp.ranking.rankers import GraspRanker, list_rankers, make_ranker, register_ranker

__all__ = ["FilterReport", "GraspRanker", "filter_grasps", "level_first", "list_rankers", "make_ranker",
           "register_ranker"]
