"""The planner names and what each one is (data only: importing this loads no planner code).

A tree search (planning/tigris.py) is set by two switches: informed sampling (else uniform) and
edge rewards (else node rewards only). TIGRIS is both on, RIG-tree both off; the two halves
between are the ablation benchmark's. A coverage pattern flies a fixed path, with no search, so
it is planned once at take-off and never replanned (`replans`).

A flight (demo, campaign) flies an *arm*: a planner's name, `NAME-once` for a tree search
planned once at take-off and never replanned (what replanning on observations is worth), or
`NAME+find` for a tree search whose reward is the probability of confirming a target
(`reward.objective: find_probability`, belief/reward.py) whatever the mission file says, or
`NAME+flat` for any planner flown by a service that is not told the mission's terrain (it plans
and checks as if the ground were flat at the origin) while the SITL still flies over it: the
contrast that shows what knowing the terrain is worth, crashes included; or `NAME+calm` for a
tree search that plans as if the air were still (`replanning.wind: calm`) whatever wind the
autopilot reports: the planner as it was before it planned in wind.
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
FIND = "+find"
FLAT = "+flat"
CALM = "+calm"
ARMS = (*PLANNERS, *(name + ONCE for name in TREE_SEARCHES), *(name + FIND for name in TREE_SEARCHES),
        *(name + FLAT for name in PLANNERS), *(name + CALM for name in TREE_SEARCHES))  # demo, campaign


class Arm(NamedTuple):
    planner: str
    replans: bool
    objective: str | None  # the reward objective it flies; None: the mission file's
    terrain: bool = True  # the service knows the mission's terrain (False: NAME+flat)
    wind: bool = True  # the service plans in the wind estimate (False: NAME+calm)


def replans(planner: str) -> bool:
    """Whether a flight with `planner` replans: a tree search does, a coverage pattern's path is fixed."""
    return planner in TREE_SEARCHES


def parse_arm(arm: str) -> Arm:
    """The `Arm` of a name: `NAME` replans if the planner does; `NAME-once` never does; `NAME+find` replans
    on the find objective."""
    if arm not in ARMS:
        raise ValueError(f"unknown planner {arm!r}; choose one of {', '.join(ARMS)}")
    if arm in PLANNERS:
        return Arm(arm, replans(arm), None)
    if arm.endswith(FIND):
        return Arm(arm.removesuffix(FIND), True, "find_probability")
    if arm.endswith(FLAT):
        name = arm.removesuffix(FLAT)
        return Arm(name, replans(name), None, terrain=False)
    if arm.endswith(CALM):
        return Arm(arm.removesuffix(CALM), True, None, wind=False)
    return Arm(arm.removesuffix(ONCE), False, None)


def arm_mission(mission, arm: str):
    """The mission an arm's service flies: the mission file's, with the arm's reward objective when it has one,
    and without its terrain for `NAME+flat`."""
    a = parse_arm(arm)
    if a.objective is not None and a.objective != mission.reward.objective:
        mission = mission.model_copy(update={"reward": mission.reward.model_copy(update={"objective": a.objective})})
    if not a.terrain and mission.terrain is not None:
        mission = mission.model_copy(update={"terrain": None})
        mission._ground = None
    return mission
