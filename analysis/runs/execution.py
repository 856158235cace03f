"""How and where a study's runs go: the one set of defaults every study command shares."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ExecutionOptions:
    """How and where a study's runs go; the command line's help, the pipeline and the study
    functions take their defaults from here.

    - ``execution``: how the built-in components run, ``in_process`` (their plain models)
      or ``fmu`` (as FMUs through FMI): the results are byte-identical, the in-process runs
      about 3.6 times faster. A single ``kiteguard run`` follows the scenario's own
      ``execution`` key instead (default ``fmu``: it shows the FMUs at work);
    - ``workers``: local sandbox processes, None for all cores;
    - ``scheduler``: the address of a Dask scheduler to send the runs to instead;
    - ``timeout``: wall-time limit of one run in s (a run that takes longer is killed and
      recorded as a time-out), None for none;
    - ``resume``: continue the study in its folder without re-running recorded evaluations.
    """

    execution: str = "in_process"
    workers: int | None = None
    scheduler: str | None = None
    timeout: float | None = None
    resume: bool = False


DEFAULT_EXECUTION = ExecutionOptions()
"""The defaults, as the command line shows them and the study functions take them."""
