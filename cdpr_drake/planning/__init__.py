"""Planning moves: trajectories, waypoint files, their checks, the feed-forward.

* :mod:`~cdpr_drake.planning.trajectories`: cable- and task-space trajectories (paper eqs. 5-7,
  splines) as Drake PiecewisePolynomials;
* :mod:`~cdpr_drake.planning.waypoints`: waypoint files;
* :mod:`~cdpr_drake.planning.checks`: a trajectory checked against the workspace, the tensions
  and the winches' limits;
* :mod:`~cdpr_drake.planning.feedforward`: the planned tensions and winch torques along a plan;
* :mod:`~cdpr_drake.planning.timing`: the fastest timing of a path within every cable limit (TOPP-RA).
"""
