"""Declaration of a component parameter: name, default, unit, meaning."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    """A tunable constant of a model, exposed as an FMI parameter.

    ``type`` is the FMI type (``Real``, ``Integer``, ``Boolean`` or ``String``);
    ``unit`` applies to ``Real`` parameters only. ``minimum`` and ``maximum`` bound
    the value (inclusive; the FMU declares them as the variable's ``min``/``max``);
    ``is_file``: a non-empty String must name an existing file.
    """

    name: str
    default: float | int | bool | str
    unit: str
    description: str
    type: str = "Real"
    minimum: float | None = None
    maximum: float | None = None
    is_file: bool = False


def defaults(parameters: tuple[Parameter, ...]) -> dict[str, float | int | bool | str]:
    """Map of parameter name to default value."""
    return {p.name: p.default for p in parameters}
