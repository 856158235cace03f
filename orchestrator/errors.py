"""Errors that name the file, key, component, variable and simulation time."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scenario or an FMU, located as precisely as known."""

    file: str
    message: str
    key: str = ""
    component: str = ""
    variable: str = ""

    def __str__(self) -> str:
        where = [self.file]
        if self.key:
            where.append(f"key '{self.key}'")
        if self.component:
            where.append(f"component '{self.component}'")
        if self.variable:
            where.append(f"variable '{self.variable}'")
        return f"{': '.join(where)}: {self.message}"


class ScenarioError(Exception):
    """A scenario that cannot run; carries every problem found."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


class SimulationError(Exception):
    """A run that stopped: an FMU status other than OK, or a NaN/Inf output."""

    def __init__(self, file: str, component: str, variable: str, time: float,
                 message: str) -> None:
        self.file, self.component, self.variable, self.time = file, component, variable, time
        where = f"{file}: component '{component}'"
        if variable:
            where += f", variable '{variable}'"
        super().__init__(f"{where}, t = {time:.6g} s: {message}")
