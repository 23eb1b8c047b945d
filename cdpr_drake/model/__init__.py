"""The robot model: the CableRobot, its files, presets, random robots, SDFormat, winch sizing.

* :mod:`~cdpr_drake.model.robot`: :class:`~cdpr_drake.model.robot.CableRobot` and its checks;
* :mod:`~cdpr_drake.model.robot_files`: robot YAML and CASPR XML files;
* :mod:`~cdpr_drake.model.presets`: the built-in robots;
* :mod:`~cdpr_drake.model.random_robots`: random spatial and suspended robots for studies;
* :mod:`~cdpr_drake.model.sdformat`: the platform as an SDFormat model for a MultibodyPlant;
* :mod:`~cdpr_drake.model.winch_sizing`: winches and cables sized where a file gives none.
"""
