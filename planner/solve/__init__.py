"""The skeleton solver: fills in every online-parameter of a plan-routine at once.

A specialisation of sampling-based task and motion planning (PDDLStream's
constraint network) over a *given* skeleton: the user supplies the sequence of
actions (:mod:`planner.actions`), the planner chooses the discrete parameters —
object(s), grasp, grasp symmetry, tool, IK branch, slot of a pallet, object
symmetry, PlannerSelect option — and a time-parameterised trajectory with its
safety certificate for every movement.

Example::

    robot = load_robot(load_cell("ur5_bin"))
    planner = Planner(robot, seed=0)            # one per worker; keeps its caches
    state = PlanState(jps=robot.home, perception={"camera": capture_result})
    lin = TrajectoryConfig(kind="linear")
    res = planner.solve(state, [
        MoveToPick("pick", "camera", TrajectoryConfig(kind="joint")),
        RelativeMove("lift", Pose(position=(0, 0, 0.25)), "world", lin),
        MoveToObjectPose("put", {"position": [0.05, 0.55, 0.12], "orientation": [1, 0, 0, 0]}),
        PlaceObject("place"),
        RelativeMove("retreat", Pose(position=(0, 0, -0.1)), "tool", lin),
    ])
    if res.ok:
        for step in res.steps:      # online-parameters, in path order
            step.trajectory         # timing.Trajectory (to_wire()) or None
            step.state_after        # the variables after the step
    else:
        res.failure.message         # "MoveToPick 'pick': no reachable grasp among …"

Search
    Depth-first over the actions. Each action turns a search node (plan state,
    collision world, previous target TCP pose) into a *lazy* stream of branches,
    best first; the next action is expanded from a branch before the stream
    produces another one, so later targets are computed only for choices that
    survived. Within an action, cheap tests come first: batched IK for all
    alternatives (reachability), then the collision check at the target
    (including attached objects), then the path and its time parameterisation.
    IK results are cached per target pose and worlds per content, so the
    branches of an action share them. Backtracking is conflict-directed: each
    failure records which parts of the state it read (joints, previous target,
    held objects, world objects, tool, pallet) and the search jumps back to the
    deepest action that set one of them, skipping alternatives that could not
    change the outcome (e.g. a fixed target inside a static obstacle fails the
    plan at once instead of after every pick candidate).

Limits and determinism
    The same state, actions and seed give the same plan: the search is bounded
    by candidate limits (:class:`SearchLimits`), never by the clock. The time
    budget of :meth:`Planner.solve` is only a safety stop; hitting it is a
    failure with ``constraint == "time_budget"``. One exception is outside this
    module: a ``planned`` motion whose direct line is blocked runs the
    sampling-based planner of :mod:`planner.motion` within
    ``max_planning_s``, so such a motion may come out differently on a slower
    machine (the direct line, tried first, is exact).

Contacts
    A pick leaves the object touching its support, a place leaves the tool
    touching the placed object. The motion right after a pick or place ignores
    the touching pairs until they separate, over at most ``contact_distance``
    (10 cm) of TCP travel; the motion right before a place (the action followed
    by PlaceObject, and every PalletizationMove) lets the held object touch
    what it is put on in the same way at its end, and the approach of a pick
    may touch the object to be picked (the retreat of a pick, part of its
    motion, leaves the touching pairs like the motion after it). Everywhere else the full world is
    checked. (The window is generous because the conservative sphere model of
    a held object reaches beyond the object itself: 4 cm below a 15 cm case.)

Modules
    :mod:`~planner.solve.state` (plan state, steps, results),
    :mod:`~planner.solve.search` (the search and :class:`Planner`),
    :mod:`~planner.solve.expanders` (one expander per action class, registered
    with ``@expander(MoveToPick, ...)``), :mod:`~planner.solve.explain` (failure
    messages from counts) and :mod:`~planner.solve.backend` (the
    :class:`MotionBackend` protocol of IK, collision and motion, and
    :class:`RealBackend`).

Certificates
    During search every path is checked with the sphere model of
    :mod:`planner.collision` (conservative: free there implies free on the
    meshes); :attr:`StepPlan.certificate` says which model and resolution. Only
    where the sphere model refuses a path that leaves or makes a contact do the
    exact shapes (coal) decide whether the contact separates in time.
"""

from planner.solve.backend import MotionBackend, MotionOutcome, RealBackend
from planner.solve.expanders import EXPANDERS, Expander, expander
from planner.solve.search import Planner, SearchLimits
from planner.solve.state import Failure, PlanResult, PlanState, StepPlan

__all__ = [
    "EXPANDERS",
    "Expander",
    "Failure",
    "MotionBackend",
    "MotionOutcome",
    "PlanResult",
    "PlanState",
    "Planner",
    "RealBackend",
    "SearchLimits",
    "StepPlan",
    "expander",
]
