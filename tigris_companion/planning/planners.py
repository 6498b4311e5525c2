"""The planner names and what each one is (data only: importing this loads no planner code).

A tree search (planning/tigris.py) is set by two switches: informed sampling (else uniform) and
edge rewards (else node rewards only). TIGRIS is both on, RIG-tree both off; the two halves
between are the ablation benchmark's. A coverage pattern flies a fixed path, with no search, so
it is planned once at take-off and never replanned (`replans`).

A flight (demo, campaign) flies an *arm*: a planner's name, or `NAME-once` for a tree search
planned once at take-off and never replanned (what replanning on observations is worth).
"""

from __future__ import annotations

from typing import NamedTuple


class SearchFlags(NamedTuple):
    informed: bool  # informed sampling (TIGRIS) instead of uniform (RIG-tree)
    edge_reward: bool  # edge rewards (TIGRIS) instead of node rewards only (RIG-tree)


TREE_SEARCHES = {"tigris": SearchFlags(True, True), "rig-tree": SearchFlags(False, False)}
HALF_SEARCHES = {"uniform+edge": SearchFlags(False, True), "informed+node": SearchFlags(True, False)}
SEARCH_FLAGS = {"rig-tree": TREE_SEARCHES["rig-tree"], **HALF_SEARCHES, "tigris": TREE_SEARCHES["tigris"]}  # RIG-tree to TIGRIS
COVERAGE_PATTERNS = ("lawnmower", "survey")  # planning/plan.py: COVERAGE_PATHS
PLANNERS = (*TREE_SEARCHES, *COVERAGE_PATTERNS)  # what the settings, the CLI and run_planner accept
ONCE = "-once"
ARMS = (*PLANNERS, *(name + ONCE for name in TREE_SEARCHES))  # what demo and campaign fly


def replans(planner: str) -> bool:
    """Whether a flight with `planner` replans: a tree search does, a coverage pattern's path is fixed."""
    return planner in TREE_SEARCHES


def parse_arm(arm: str) -> tuple[str, bool]:
    """(planner, replan) of an arm: `NAME` replans if the planner does; `NAME-once` never does."""
    if arm not in ARMS:
        raise ValueError(f"unknown planner {arm!r}; choose one of {', '.join(ARMS)}")
    if arm in PLANNERS:
        return arm, replans(arm)
    return arm.removesuffix(ONCE), False
