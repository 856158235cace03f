"""The resumable ensemble runner that every study (``ss``, ``mc``, the evaluation) goes through.

A study directory holds ``settings.json`` (what the study is; a resume must
match it) and ``records.jsonl``, an append-only log with one line per finished
evaluation, written and flushed as it completes: its ``id`` (unique in the
study), the study's own fields (level, chain, seed, ...), and the outcome:
``g``, ``status`` (``ok``, ``crash``, ``error``, ``timeout``), ``error``,
``csv`` (the kept run data, relative to ``csv/``) and ``run`` (the run's
summary fields). :func:`run_ensemble` takes every evaluation it finds there and
evaluates only the others, so a study killed at any moment and resumed ends
with the same records, each id exactly once: a killed evaluation is re-run, a
recorded one never is. A last line cut by a kill is dropped on resume. The file names are
those of :class:`.layout.StudyLayout`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .execution import ExecutionOptions
from .layout import StudyLayout
from .outcomes import ERROR, TIMEOUT, VALID, Evaluator, OnResult, Outcome, Sample, complete

MAX_ERROR_FRACTION = 0.01
"""Default limit of the share of evaluations without information (errors, time-outs)."""


class StudyError(RuntimeError):
    """The study directory does not fit the requested study (exists, other settings, diverged)."""


def clean(obj: Any) -> Any:
    """Replace non-finite floats by None (recursively) so the JSON is strict."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    return obj


def write_json(path: Path, obj: Any) -> None:
    """Write strict JSON atomically (a kill leaves the old file or the new one)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(clean(obj), indent=1) + "\n")
    os.replace(tmp, path)


class Journal:
    """``settings.json`` and the append-only ``records.jsonl`` of a study directory."""

    def __init__(self, out: Path, settings: dict[str, Any], resume: bool = False) -> None:
        self.out = Path(out)
        self.layout = StudyLayout(self.out)
        self.settings = json.loads(json.dumps(clean(settings)))
        self.done: dict[int, dict[str, Any]] = {}
        self.n_reused = 0
        self.n_evaluated = 0
        stored = self.layout.settings
        if stored.exists():
            if not resume:
                raise StudyError(f"{self.out} holds a study already; resume it or choose "
                                 f"another directory")
            old = json.loads(stored.read_text())
            if old != self.settings:
                raise StudyError(f"{self.out}: settings differ from the stored study: "
                                 f"{old} != {self.settings}")
            self._load(self.layout.records)
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(stored, self.settings)
        self._log: IO[str] = self.layout.records.open("a")

    def _load(self, records: Path) -> None:
        """Read the finished records; drop a last line cut by a kill."""
        if not records.exists():
            return
        text = records.read_bytes()
        good = text.rfind(b"\n") + 1
        if good < len(text):
            with records.open("r+b") as f:
                f.truncate(good)
        self.done.update(_parse_records(text))

    def append(self, record: dict[str, Any]) -> None:
        """Log one finished evaluation (flushed at once)."""
        self._log.write(json.dumps(clean(record)) + "\n")
        self._log.flush()
        self.done[int(record["id"])] = record
        self.n_evaluated += 1

    def records(self) -> list[dict[str, Any]]:
        """All records, by id."""
        return [self.done[k] for k in sorted(self.done)]

    def close(self) -> None:
        self._log.close()


def _parse_records(text: bytes) -> dict[int, dict[str, Any]]:
    """The whole lines of a journal by id (a later line of an id replaces an earlier one,
    as on resume); a last line cut by a kill is left out."""
    done: dict[int, dict[str, Any]] = {}
    for line in text[:text.rfind(b"\n") + 1].decode().splitlines():
        if line.strip():
            rec = json.loads(line)
            done[int(rec["id"])] = rec
    return done


def read_records(folder: str | Path, missing_ok: bool = False) -> list[dict[str, Any]]:
    """The records of the study in ``folder`` by id, as :meth:`Journal.records` gives them,
    read without opening the study (it may be running). Without a ``records.jsonl``: ``[]``
    if ``missing_ok``, else a :class:`StudyError`."""
    path = StudyLayout(Path(folder)).records
    if not path.is_file():
        if missing_ok:
            return []
        raise StudyError(f"{folder}: no records.jsonl (not a study, or its raw data were not "
                         "kept)")
    done = _parse_records(path.read_bytes())
    return [done[k] for k in sorted(done)]


def outcome_record(outcome: Outcome) -> dict[str, Any]:
    """The outcome's fields of a record."""
    return {"g": outcome.g, "status": outcome.status, "error": outcome.error,
            "csv": outcome.csv, "run": outcome.run}


def record_outcome(record: dict[str, Any]) -> Outcome:
    """The outcome a record holds."""
    g = math.nan if record["g"] is None else float(record["g"])
    return Outcome(g, record["status"], record["error"], record.get("run"), record.get("csv"))


def run_ensemble(journal: Journal, evaluator: Evaluator,
                 items: Sequence[tuple[int, Sample, dict[str, Any]]],
                 on_result: OnResult | None = None) -> list[Outcome]:
    """Outcomes of ``items`` (id, sample, record fields) in order.

    Recorded ids are taken from the journal; the others are evaluated together
    and each is recorded as it completes.
    """
    outcomes: list[Outcome | None] = [None] * len(items)
    missing = []
    for i, (key, _, _) in enumerate(items):
        if key in journal.done:
            outcomes[i] = record_outcome(journal.done[key])
            journal.n_reused += 1
            if on_result is not None:
                on_result(i, outcomes[i])
        else:
            missing.append(i)
    if missing:
        def record(j: int, outcome: Outcome) -> None:
            i = missing[j]
            key, _, fields = items[i]
            journal.append({"id": key, **fields, **outcome_record(outcome)})
            outcomes[i] = outcome
            if on_result is not None:
                on_result(i, outcome)

        evaluator.map([items[i][1] for i in missing], record)
    return complete(outcomes)


def fly(out: Path, settings: dict[str, Any], model: Any,
        items: Sequence[tuple[int, Sample, dict[str, Any]]], options: ExecutionOptions,
        progress: str | None = None) -> list[dict[str, Any]]:
    """The records of ``items`` run by ``model`` through the resumable journal in ``out``.

    Recorded items are taken from the journal (``options.resume``), the others run as
    ``options`` say; the journal is closed whatever happens, so a kill loses nothing
    recorded. ``progress`` names a progress bar (tqdm) that counts every item.
    """
    journal = Journal(out, settings, options.resume)
    bar = None
    if progress is not None:
        from tqdm import tqdm

        bar = tqdm(total=len(items), desc=progress, unit="run")
    try:
        if any(key not in journal.done for key, _, _ in items):
            with open_executor(model, options) as executor:
                run_ensemble(journal, executor, items,
                             None if bar is None else (lambda i, o: bar.update()))
        elif bar is not None:
            bar.update(len(items))
    finally:
        journal.close()
        if bar is not None:
            bar.close()
    return journal.records()


@contextlib.contextmanager
def open_executor(model: Any, options: ExecutionOptions) -> Iterator[Evaluator]:
    """The options' local sandboxes (all cores unless ``workers``) or Dask ``scheduler``."""
    from .executors import DaskExecutor, LocalExecutor

    if options.scheduler:
        from distributed import Client

        with Client(options.scheduler) as client:
            yield DaskExecutor(model, client, options.timeout)
        return
    executor = LocalExecutor(model, options.workers or os.cpu_count() or 1, options.timeout)
    try:
        yield executor
    finally:
        executor.close()


def error_report(records: Sequence[dict[str, Any]], limit: float,
                 n_listed: int = 20) -> dict[str, Any]:
    """Counts by status, the share without information and whether it passes ``limit``."""
    n = len(records)
    counts = {s: sum(r["status"] == s for r in records) for s in (*VALID, ERROR, TIMEOUT)}
    bad = [r for r in records if r["status"] not in VALID]
    fraction = len(bad) / n if n else 0.0
    return {"counts": counts, "error_fraction": fraction, "limit": limit,
            "over_limit": fraction > limit,
            "first": [{"id": r["id"], "status": r["status"], "error": r["error"]}
                      for r in bad[:n_listed]]}


def warn_errors(report: dict[str, Any], what: str) -> None:
    """Say loudly on stderr that a study's error share passed its limit."""
    if not report["over_limit"]:
        return
    counts = report["counts"]
    print(f"\nWARNING: {what}: {100 * report['error_fraction']:.2f} % of the evaluations gave "
          f"no result ({counts[ERROR]} errors, {counts[TIMEOUT]} time-outs), above the limit "
          f"of {100 * report['limit']:.2f} %. The probabilities are conditional on a "
          f"successful evaluation and may be wrong. First ones:", file=sys.stderr)
    for r in report["first"][:5]:
        print(f"  id {r['id']}: {r['status']}: {r['error']}", file=sys.stderr)
