"""Scenario files: load YAML, apply ``--set`` overrides, validate against the schema.

The format is documented in ``docs/scenarios.md`` and by ``schema/scenario.schema.json``.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import jsonschema

from . import strict_yaml
from .errors import Problem, ScenarioError
from .registry import roles
from .sensor_noise import SensorNoise
from .sensor_noise import parse as parse_sensor_noise
from .uncertain import Uncertain, args_problem, inverse_cdf
from .uncertain import parse as parse_uncertain
from .upset import Upset

SCHEMA_PATH = Path(__file__).resolve().parent / "schema" / "scenario.schema.json"
EXECUTIONS = ("fmu", "in_process")
MAX_STEPS = 1e9  # base steps of one run
NOISE_RATE = 10.0  # Hz, rate of the standard-normal noise samples (paper)
NOISE_CHANNELS = ("eta_u", "eta_v", "eta_w")
BUILTIN_PREFIX = "builtin:"


@lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The JSON Schema of the scenario format, with the roles of the registry filled in.

    The shipped file leaves the role list empty: the role contracts are its one source.
    """
    data = json.loads(SCHEMA_PATH.read_text())
    data["$defs"]["role"]["enum"] = list(roles())
    data["properties"]["components"]["properties"] = {
        role: {"$ref": "#/$defs/component"} for role in roles()}
    return data


@dataclass(frozen=True)
class VariableMap:
    """How one role variable appears in an FMU: its name and ``fmu = scale * si + offset``."""

    name: str
    scale: float = 1.0
    offset: float = 0.0
    transform: bool = False  # the scenario states a unit transform (scale/offset given)

    @property
    def is_identity(self) -> bool:
        return self.scale == 1.0 and self.offset == 0.0


@dataclass
class Component:
    """One role of a scenario and the FMU that fills it."""

    role: str
    fmu: str
    step_size: float
    parameters: dict[str, Any] = field(default_factory=dict)
    mapping: dict[str, VariableMap] = field(default_factory=dict)

    @property
    def builtin(self) -> bool:
        return self.fmu.startswith(BUILTIN_PREFIX)

    def fmu_name(self, role_variable: str) -> VariableMap:
        return self.mapping.get(role_variable, VariableMap(role_variable))


@dataclass(frozen=True)
class Override:
    """A manipulator: input ``role.variable`` is ``value`` for start <= t < stop.

    ``value`` "hold" keeps the value the input had at the start. With ``onset`` (a
    distribution and its two arguments, as in ``uncertain``) the start is drawn per run
    from one standard-normal value of theta; ``duration`` then sets the stop.
    """

    role: str
    variable: str
    value: float | bool | str
    start: float
    stop: float
    onset: tuple[str, tuple[float, float]] | None = None
    duration: float | None = None

    @property
    def hold(self) -> bool:
        return self.value == "hold"

    def window(self, z: float | None, stop_time: float) -> tuple[float, float]:
        """(start, stop) of one run; ``z`` is its onset's standard-normal value."""
        start = self.start if self.onset is None else inverse_cdf(*self.onset, float(z), 0.0,
                                                                  stop_time)
        return start, (start + self.duration if self.duration is not None else self.stop)


@dataclass
class Scenario:
    """A validated scenario: plain data, nothing loaded or built."""

    file: str
    name: str
    stop_time: float
    step_size: float
    components: dict[str, Component]
    order: list[str]
    seed: int | None
    theta_file: Path | None
    connections: dict[str, str | float | bool]
    log_signals: list[str] | None  # None: all outputs
    log_interval: float
    output: Path
    raw: dict[str, Any]
    execution: str = "fmu"  # how built-in components run: "fmu" or "in_process"
    overrides: list[Override] = field(default_factory=list)
    stop_when: tuple[str, float] | None = None  # (signal, value): end once it is above
    upset: Upset | None = None  # what a study of the scenario counts (None: the study's default)
    uncertain: list[Uncertain] = field(default_factory=list)  # drawn per run from theta
    sensor_noise: list[SensorNoise] = field(default_factory=list)  # a theta channel each

    @property
    def base_dir(self) -> Path:
        return Path(self.file).resolve().parent

    @property
    def noise_columns(self) -> list[str]:
        """Theta's noise columns: the wind's eta_u, eta_v, eta_w, then one per sensor noise."""
        return list(NOISE_CHANNELS) + [e.name for e in self.sensor_noise]

    @property
    def scalar_names(self) -> list[str]:
        """Theta's single values, in order: each uncertain parameter, then each drawn onset."""
        return [e.name for e in self.uncertain] + [
            f"manipulators.{k}.start" for k, o in enumerate(self.overrides) if o.onset]


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``key.path=value``; the value is parsed as YAML (numbers, booleans, lists)."""
    if "=" not in text:
        raise ValueError(f"--set expects key.path=value, got {text!r}")
    key, value = text.split("=", 1)
    parts = key.strip().split(".")
    if parts[0] == "connections" and len(parts) > 2:
        parts = ["connections", ".".join(parts[1:])]
    elif parts[0] == "uncertain" and len(parts) > 2:  # the entry's name is role.parameter
        parts = ["uncertain", ".".join(parts[1:3])] + parts[3:]
    try:
        return parts, strict_yaml.load(value)
    except strict_yaml.YamlError as exc:
        raise ValueError(f"--set {text}: the value is {exc}") from None


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Return a copy of ``data`` with every ``key.path=value`` applied."""
    data = copy.deepcopy(data)
    for text in overrides:
        parts, value = parse_override(text)
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {text}: '{part}' is not a mapping")
        node[parts[-1]] = value
    return data


def schema_problems(file: str, data: Any, against: dict[str, Any]) -> list[Problem]:
    """Every way ``data`` breaks the JSON Schema ``against``, each naming its key."""
    validator = jsonschema.Draft202012Validator(against)
    problems = []
    for err in sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path)):
        path = [str(p) for p in err.absolute_path]
        message = err.message
        if err.validator == "additionalProperties" and isinstance(err.instance, dict):
            allowed = list(err.schema.get("properties", {}))
            unknown = [k for k in err.instance if k not in allowed]
            for key in unknown:
                hint = difflib.get_close_matches(key, allowed, n=1)
                msg = f"unknown key '{key}'"
                msg += (f" (did you mean '{hint[0]}'?)" if hint
                        else f"; allowed: {', '.join(allowed)}")
                problems.append(Problem(file, msg, key=".".join(path + [key]),
                                        **_where(path + [key])))
            continue
        problems.append(Problem(file, message, key=".".join(path), **_where(path)))
    return problems


def _where(path: list[str]) -> dict[str, str]:
    """The component (and the parameter of an ``uncertain`` entry) a key path names."""
    if len(path) > 1 and path[0] == "components":
        return {"component": path[1]}
    if len(path) > 1 and path[0] == "uncertain" and "." in path[1]:
        role, parameter = path[1].split(".", 1)
        return {"component": role, "variable": parameter}
    return {}


def builtin_scenarios() -> dict[str, Path]:
    """The scenarios shipped with kiteguard, by name."""
    from kiteguard import scenarios

    folder = Path(next(iter(scenarios.__path__)))
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


def resolve_scenario(name_or_path: str | Path) -> Path:
    """A scenario file path, or the file of the built-in scenario of that name."""
    path = Path(name_or_path)
    if path.is_file() or path.suffix in (".yaml", ".yml"):
        return path
    return builtin_scenarios().get(str(name_or_path), path)


def scenario_reference(path: str | Path) -> str:
    """How a study records the scenario it flew: a built-in scenario by its name, the same on
    every machine and install (``load_scenario`` reads it back); any other file by its
    absolute path."""
    resolved = resolve_scenario(path).resolve()
    for name, file in builtin_scenarios().items():
        if file.resolve() == resolved:
            return name
    return str(resolved)


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read, override and validate a scenario file; raise :class:`ScenarioError`.

    ``path`` may also name a built-in scenario (``default``, ...).
    """
    path = resolve_scenario(path)
    return _build(str(path), path, read_validated(path, overrides, schema(), "a scenario"))


def read_validated(path: Path, overrides: list[str] | None, against: dict[str, Any],
                   what: str) -> dict[str, Any]:
    """A YAML mapping file read strictly, with ``--set`` overrides applied and validated
    against the JSON Schema ``against``; every problem names the file and the key.

    ``what`` names the kind of file in the messages ("a scenario").
    """
    file = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError([Problem(file, f"file not found ({what} was expected)")]) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError([Problem(file, f"not UTF-8 text ({exc.reason} at byte "
                                     f"{exc.start})")]) from None
    except OSError as exc:
        raise ScenarioError([Problem(file, f"cannot read the file: {exc.strerror}")]) from None
    try:
        data = strict_yaml.load(text)
    except strict_yaml.YamlError as exc:
        raise ScenarioError([Problem(file, str(exc))]) from None
    if not isinstance(data, dict):
        raise ScenarioError([Problem(file, f"{what} must be a YAML mapping")])
    problems = [Problem(file, message, key=key, **_where(key.split(".")))
                for key, message in strict_yaml.walk_problems(data)]
    if problems:
        raise ScenarioError(problems)
    try:
        data = apply_overrides(data, overrides or [])
    except ValueError as exc:
        raise ScenarioError([Problem(file, str(exc))]) from None
    problems = [Problem(file, f"{message} (from --set)", key=key, **_where(key.split(".")))
                for key, message in strict_yaml.walk_problems(data)]
    problems += schema_problems(file, data, against) if not problems else []
    if problems:
        raise ScenarioError(problems)
    return data


def _multiple(value: float, base: float) -> bool:
    """``value`` is a whole number (>= 1, at most MAX_STEPS) of ``base``."""
    ratio = value / base
    if not 0.5 <= ratio <= MAX_STEPS:
        return False
    k = round(ratio)
    return k >= 1 and abs(k * base - value) <= 1e-9 * max(value, 1.0)


def _build(file: str, path: Path, data: dict[str, Any]) -> Scenario:
    problems: list[Problem] = []
    base = float(data["step_size"])
    components = {}
    for role, spec in data["components"].items():
        step = float(spec.get("step_size", base))
        if not _multiple(step, base):
            problems.append(Problem(file, f"step_size {step} is not a multiple of the base "
                                    f"step {base}", key=f"components.{role}.step_size",
                                    component=role))
        fmu = spec["fmu"]
        if fmu.startswith(BUILTIN_PREFIX) and fmu[len(BUILTIN_PREFIX):] != role:
            problems.append(Problem(file, f"'{fmu}' cannot fill role '{role}'; its built-in "
                                    f"is '{BUILTIN_PREFIX}{role}'",
                                    key=f"components.{role}.fmu", component=role))
        mapping = {}
        for var, m in spec.get("mapping", {}).items():
            mapping[var] = (VariableMap(m) if isinstance(m, str) else
                            VariableMap(m["name"], float(m.get("scale", 1.0)),
                                        float(m.get("offset", 0.0)),
                                        "scale" in m or "offset" in m))
        components[role] = Component(role, fmu, step, dict(spec.get("parameters", {})), mapping)
    order = list(data.get("order", [r for r in roles() if r in components]))
    missing = [r for r in components if r not in order]
    extra = [r for r in order if r not in components]
    if missing or extra:
        problems.append(Problem(file, f"order must list exactly the scenario's components "
                                f"(missing: {missing}, not in components: {extra})", key="order"))
    stop = float(data["stop_time"])
    if stop / base > MAX_STEPS:
        problems.append(Problem(file, f"{stop / base:.3g} steps of {base} s: at most "
                                f"{MAX_STEPS:.0e} per run", key="stop_time"))
    elif not _multiple(stop, base):
        problems.append(Problem(file, f"stop_time {stop} is not a multiple of step_size {base}",
                                key="stop_time"))
    noise = data.get("noise", {})
    if "seed" in noise and type(noise["seed"]) is not int:
        problems.append(Problem(file, f"seed {noise['seed']!r} is not an integer",
                                key="noise.seed"))
    logging = data.get("logging", {})
    interval = float(logging.get("interval", base))
    if not _multiple(interval, base):
        problems.append(Problem(file, f"logging interval {interval} is not a multiple of the "
                                f"base step {base}", key="logging.interval"))
    name = data.get("name", path.stem)
    signals = logging.get("signals", "all")
    overrides = []
    for k, m in enumerate(data.get("manipulators", [])):
        role, var = m["override"].split(".", 1)
        start = m.get("start", 0.0)
        onset = next(iter(start.items())) if isinstance(start, dict) else None
        override = Override(role, var, m["value"], 0.0 if onset else float(start),
                            float(m.get("stop", math.inf)),
                            (onset[0], (float(onset[1][0]), float(onset[1][1]))) if onset
                            else None, float(m["duration"]) if "duration" in m else None)
        overrides.append(override)
        where = {"key": f"manipulators.{k}", "component": role, "variable": var}
        wrong_onset = args_problem(*override.onset) if onset else None
        if wrong_onset:
            problems.append(Problem(file, wrong_onset,
                                    **{**where, "key": f"manipulators.{k}.start"}))
        elif onset and "stop" in m:
            problems.append(Problem(file, "a drawn start takes a duration, not a stop", **where))
        elif override.stop <= override.start:
            problems.append(Problem(file, "stop must be later than start", **where))
    sensor_noise, found = parse_sensor_noise(file, data.get("sensor_noise", {}), components)
    problems += found
    uncertain, found = parse_uncertain(file, data.get("uncertain", {}), components)
    problems += found
    if problems:
        raise ScenarioError(problems)
    return Scenario(
        file=file, name=name, stop_time=stop, step_size=base,
        components=components, order=order, seed=noise.get("seed"),
        theta_file=(path.resolve().parent / noise["theta"]) if "theta" in noise else None,
        connections=dict(data.get("connections", {})),
        log_signals=None if signals == "all" else list(signals), log_interval=interval,
        output=Path(logging.get("output", Path("results") / name)), raw=data,
        execution=data.get("execution", "fmu"), overrides=overrides,
        stop_when=(data["stop_when"]["signal"], float(data["stop_when"]["above"]))
        if "stop_when" in data else None,
        upset=Upset.from_json(data["upset"]) if "upset" in data else None,
        uncertain=uncertain, sensor_noise=sensor_noise,
    )
