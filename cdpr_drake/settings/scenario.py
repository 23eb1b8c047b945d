"""A scenario: one typed YAML file naming everything a run needs (robot, plan, settings, faults, controller,
hardware), loaded by Drake's ``yaml_load_typed`` into the dataclasses below, as manipulation's scenarios are.

    robot: examples/robot_minimal.yaml      # a preset name or a robot file
    waypoints: examples/waypoints_paper.yaml  # optional; default: the robot's default move
    settings: {controller: pid, encoders: {noise: 1.0e-4}}   # SimulationConfig's keys and groups
    faults: [{kind: cable_break, cable: top_pp, time: 1.5}]
    controller: my_package.my_module:make_controller      # optional: a user's factory(robot, config) -> System
    hardware: {enabled: true}                # the loop over LCM against the driver simulator

Relative file names are taken from the scenario file's folder. Settings the
file leaves out are the robot's shipped settings (or the defaults), as for
``cdpr-drake simulate --config``.
"""

# No "from __future__ import annotations": yaml_load_typed reads the dataclasses' annotations as types.
import dataclasses
import math
import os
import typing
import warnings

from pydrake.common.yaml import yaml_load_typed

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import ConfigError, SettingsRenamedWarning
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.waypoints import load_waypoints
from cdpr_drake.settings.simulation import (
    SimulationConfig,
    config_from_dict,
    default_settings,
    nested,
    schema_values,
    settings_schema,
    typed_text,
)

_SETTINGS = settings_schema(SimulationConfig)


@dataclasses.dataclass
class FaultSpec:
    """One injected fault: kind (cable_break, winch_saturation, encoder_slip, encoder_noise), the cable (name or
    index), its time (s) and value (N m for winch_saturation, rad for the encoders; none for a break)."""

    kind: str = ""
    cable: typing.Union[str, int] = ""  # noqa: UP007 (a name or an index, as --fault takes it)
    time: float = 0.0
    value: typing.Optional[float] = None  # noqa: UP045 (yaml_load_typed reads typing.Optional)

    def spec(self) -> str:
        """The ``KIND:CABLE:TIME[:VALUE]`` text of ``--fault``."""
        return ":".join(
            [self.kind, str(self.cable), repr(self.time)] + ([] if self.value is None else [repr(self.value)])
        )


@dataclasses.dataclass
class HardwareOptions:
    """enabled: run the loop through the LCM hardware interface; lcm_url: the LCM transport (in-process
    ``memq://`` by default); driver_simulator: answer it with the simulated station (the only way the command
    line runs it; a real robot's drives answer the same channels, docs/simulation.md)."""

    enabled: bool = False
    lcm_url: str = "memq://"
    driver_simulator: bool = True


@dataclasses.dataclass
class Scenario:
    """A run: see the module docstring. ``settings`` holds every SimulationConfig key (the file's over the
    robot's shipped ones); ``t_final`` (s) defaults to the plan's end plus 0.5 s."""

    robot: str = ""
    waypoints: str = ""
    mode: str = ""
    space: str = ""
    settings: typing.Any = dataclasses.field(default_factory=_SETTINGS)
    faults: typing.List[FaultSpec] = dataclasses.field(default_factory=list)  # noqa: UP006
    controller: str = ""
    hardware: HardwareOptions = dataclasses.field(default_factory=HardwareOptions)
    t_final: typing.Optional[float] = None  # noqa: UP045

    def config(self) -> SimulationConfig:
        """The settings as a checked :class:`SimulationConfig`."""
        values = self.settings if isinstance(self.settings, dict) else dataclasses.asdict(self.settings)
        return config_from_dict(values, "scenario settings")


_FIELDS = {f.name for f in dataclasses.fields(Scenario)}
MAX_T_FINAL = 1e6
"""The latest a scenario may run to (s), as a waypoint's time: beyond it a value is a typo."""


def _schema() -> type:
    """Scenario with ``settings`` typed as the settings' file schema (what yaml_load_typed reads)."""
    return dataclasses.make_dataclass(
        "ScenarioFile",
        [
            (f.name, _SETTINGS if f.name == "settings" else typing.get_type_hints(Scenario)[f.name], f)
            for f in dataclasses.fields(Scenario)
        ],
    )


def load_scenario(path: str, robot_settings: typing.Callable[[str], SimulationConfig] | None = None) -> Scenario:
    """Reads a scenario file (strict YAML: size cap, UTF-8, unique keys) into a :class:`Scenario`.

    ``robot_settings(robot)``: the settings a robot ships (default:
    :func:`cdpr_drake.settings.simulation.default_settings` of the robot); the file's ``settings`` are laid
    over them. File names in it are made relative to the file's folder. A scenario without ``robot`` runs
    its waypoint file's robot, else the seed (``robot`` is then "").
    """
    max_bytes, max_nodes = input_checks.SETTINGS_FILE
    text = input_checks.read_text(path, ConfigError, max_bytes)
    data = input_checks.parse_yaml(text, path, ConfigError, max_nodes)
    if data is None:  # an empty file (or only comments): every field at its default
        data = {}
    input_checks.mapping(data, path, ConfigError, _FIELDS)
    if "settings" in data and data["settings"] is None:  # "settings:" with every line under it commented out
        data = {name: value for name, value in data.items() if name != "settings"}
    settings = data.get("settings", {})
    config_from_dict(settings, f"{path}: settings")  # keys, types and ranges as read: "false" is text, 010 is ten
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SettingsRenamedWarning)  # an old flat key: warned once, just above
        data = {**data, "settings": nested(settings, path)} if "settings" in data else data
    hints = typing.get_type_hints(Scenario)
    for name, value in data.items():
        if name != "settings":
            input_checks.of_type(value, hints[name], f"{path}: field '{name}'", ConfigError)
    for i, fault in enumerate(data.get("faults") or []):
        cable = fault.get("cable")
        if isinstance(cable, str) and cable.strip().isdigit():  # quoted: text, yet --fault would read an index
            raise ConfigError(
                f"{path}: field 'faults'[{i}]: field 'cable': {cable!r} is quoted; write {cable.strip()} for the "
                "cable's index, or its name"
            )
    robot = data.get("robot", "")
    if not isinstance(robot, str):
        raise ConfigError(
            f"{path}: field 'robot': expected a preset name or a robot file, got {input_checks.short(robot)}"
        )
    folder = os.path.dirname(os.path.abspath(path))
    robot = _relative(robot, folder) if robot else ""
    waypoints = data.get("waypoints")
    if not robot and isinstance(waypoints, str) and waypoints:  # the waypoint file's robot, else the seed
        robot_of_plan = load_waypoints(_relative(waypoints, folder)).robot
    else:
        robot_of_plan = None
    named = robot or robot_of_plan or "seed"
    base = robot_settings(named) if robot_settings else default_settings(CableRobot.load(named))
    schema = _schema()
    defaults = schema(settings=schema_values(_SETTINGS, base))
    try:
        loaded = yaml_load_typed(schema=schema, data=typed_text(data), defaults=defaults)
    except OverflowError:
        raise ConfigError(f"{path}: a number is beyond the range of a float") from None
    except (RuntimeError, ValueError, TypeError) as e:
        raise ConfigError(f"{path}: {e}") from None
    values = {f.name: getattr(loaded, f.name) for f in dataclasses.fields(Scenario)}
    values["robot"] = robot
    if values["waypoints"]:
        values["waypoints"] = _relative(values["waypoints"], folder)
    scenario = Scenario(**values)
    if scenario.t_final is not None and not 0 < scenario.t_final <= MAX_T_FINAL:
        what = "is out of range" if math.isfinite(scenario.t_final) else "is not a finite time; expected one in"
        raise ConfigError(f"{path}: field 't_final': {scenario.t_final:.6g} s {what} (0, {MAX_T_FINAL:g}] s")
    scenario.config()  # the settings' ranges, now, naming the file
    for name, allowed in (("mode", ("", "stop", "through")), ("space", ("", "task", "cable"))):
        if values[name] not in allowed:
            raise ConfigError(f"{path}: field '{name}': {values[name]!r} is not one of {', '.join(allowed[1:])}")
    return scenario


def _relative(name: str, folder: str) -> str:
    """``name`` as a path from ``folder`` when it names a file there (a preset name is kept)."""
    candidate = os.path.join(folder, name)
    return candidate if not os.path.isabs(name) and os.path.exists(candidate) else name


__all__ = ["FaultSpec", "HardwareOptions", "Scenario", "load_scenario"]
