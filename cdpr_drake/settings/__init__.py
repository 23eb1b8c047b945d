"""What a run is set to: the simulation's settings, scenario files, faults, the resolved loop.

* :mod:`~cdpr_drake.settings.simulation`: :class:`~cdpr_drake.settings.simulation.SimulationConfig`
  and its presets;
* :mod:`~cdpr_drake.settings.scenario`: scenario files (a robot, settings and a plan together);
* :mod:`~cdpr_drake.settings.fault_schedule`: the faults to inject into a run;
* :mod:`~cdpr_drake.settings.resolution`: a run's "auto" settings resolved from the robot, the loop
  checked before the run.
"""
