"""Mutation score of the physics and statistics modules: how many small bugs the tests catch.

Run as ``python tests/benchmarks/mutation.py [--modules aero subset ...] [--max-mutants 30]
[--seed 0] [--out mutation.json]`` (not part of the test run: about 10 s a mutant on one core).

Each module's source is parsed and every site of one of these mutations is listed:
``+ <-> -``, ``* <-> /``, ``< <-> <=``, ``> <-> >=``, ``== <-> !=``, ``and <-> or``,
``min <-> max``, ``True <-> False``, a unary minus dropped, a number changed (an integer
``n -> n + 1``, a float ``x -> 1.5 x``, ``0.0 -> 1.0``); messages of raised errors,
annotations and decorators are left alone. Up to ``--max-mutants`` sites per module are drawn
(seeded) and applied one at a time to a scratch copy of the sources, which the module's fast
tests (``TARGETS``) then run against (``pytest -x``, the package imported from the copy; first
on the unmutated source as ``ast.unparse`` writes it, which must pass); a mutant is killed when
they fail or time out. Prints the score per module and every surviving mutant, and writes
them as JSON.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("fmus", "analysis", "orchestrator", "scenarios")  # kiteguard.<name> <- <name>/

TARGETS: dict[str, tuple[str, list[str]]] = {
    # name: (module file, pytest arguments: the module's fast tests)
    "aero": ("fmus/aircraft/aero.py", ["tests/test_aero_reference.py"]),
    "tether": ("fmus/tether_winch/model.py", ["tests/test_tether_winch.py"]),
    "wind": ("fmus/wind/model.py", ["tests/test_wind.py"]),
    "subset": ("analysis/generation/subset.py",
               ["tests/test_subset_statistics.py", "tests/test_subset.py",
                "-k", "not sigkill and not cli and not journal"]),
    "features": ("fmus/monitor/features.py", ["tests/test_features.py"]),
    "selection": ("analysis/prediction/selection.py",
                  ["tests/test_selection.py", "tests/test_leakage.py"]),
    "inversion": ("fmus/controller/inversion.py",
                  ["tests/test_inversion.py",
                   "tests/test_controller.py::test_the_recorded_inputs_give_the_pinned_outputs"]),
}

_SWAP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
         ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
         ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.And: ast.Or, ast.Or: ast.And}


@dataclass
class Mutant:
    module: str
    index: int  # the site's position in the module's list
    line: int
    change: str
    outcome: str = ""  # killed, survived, timeout
    seconds: float = 0.0


def _skipped(tree: ast.AST) -> set[int]:
    """Ids of nodes not to mutate: annotations, decorators and the arguments of raised errors."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        parts: list[ast.AST | None] = []
        if isinstance(node, ast.Raise):
            parts = [node.exc]
        elif isinstance(node, ast.AnnAssign):
            parts = [node.annotation]
        elif isinstance(node, ast.arg):
            parts = [node.annotation]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            parts = [node.returns, *node.decorator_list]  # @njit(cache=True): not behaviour
        for part in parts:
            if part is not None:
                skip.update(id(n) for n in ast.walk(part))
    return skip


def _sites(tree: ast.AST) -> list[tuple[ast.AST, str, int]]:
    """(node, kind, position) of every mutation site, in a fixed order."""
    skip = _skipped(tree)
    sites = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, (ast.BinOp, ast.BoolOp)) and type(node.op) in _SWAP:
            sites.append((node, "op", 0))
        elif isinstance(node, ast.Compare):
            sites.extend((node, "compare", k) for k, op in enumerate(node.ops)
                         if type(op) in _SWAP)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            sites.append((node, "neg", 0))
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float, bool):
            sites.append((node, "constant", 0))
        elif isinstance(node, ast.Name) and node.id in ("min", "max"):
            sites.append((node, "minmax", 0))
    return sites


def _apply(node: ast.AST, kind: str, k: int) -> str:
    """Mutate ``node`` in place; describe the change."""
    if kind == "op":
        old = type(node.op).__name__
        node.op = _SWAP[type(node.op)]()
        return f"{old} -> {type(node.op).__name__}"
    if kind == "compare":
        old = type(node.ops[k]).__name__
        node.ops[k] = _SWAP[type(node.ops[k])]()
        return f"{old} -> {type(node.ops[k]).__name__}"
    if kind == "minmax":
        old = node.id
        node.id = "max" if old == "min" else "min"
        return f"{old} -> {node.id}"
    if kind == "constant":
        old = node.value
        if isinstance(old, bool):
            node.value = not old
        elif isinstance(old, int):
            node.value = old + 1
        else:
            node.value = 1.0 if old == 0.0 else 1.5 * old
        return f"{old!r} -> {node.value!r}"
    raise AssertionError(kind)


class _DropMinus(ast.NodeTransformer):
    def __init__(self, target: ast.AST) -> None:
        self.target = target

    def visit_UnaryOp(self, node: ast.UnaryOp) -> ast.AST:
        if node is self.target:
            return self.generic_visit(node).operand
        return self.generic_visit(node)


def mutated_source(source: str, index: int) -> tuple[str, int, str]:
    """The source with mutation site ``index`` applied: (text, line, change)."""
    tree = ast.parse(source)
    node, kind, k = _sites(tree)[index]
    line = node.lineno
    if kind == "neg":
        tree = _DropMinus(node).visit(tree)
        change = "-x -> x"
    else:
        change = _apply(node, kind, k)
    return ast.unparse(tree), line, change


def scratch_copy(root: Path) -> tuple[Path, Path]:
    """A copy of the sources and tests, importable as ``kiteguard`` from ``<root>/site``."""
    repo, site = root / "repo", root / "site" / "kiteguard"
    site.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in PACKAGES + ("tests",):
        shutil.copytree(REPO / name, repo / name, ignore=ignore)
    shutil.copy(REPO / "pyproject.toml", repo)
    for name in PACKAGES:
        (site / name).symlink_to(repo / name)
    return repo, site.parent


def run_tests(repo: Path, env: dict[str, str], args: list[str], timeout: float
              ) -> tuple[str, float]:
    start = time.perf_counter()
    try:
        # -m "": the targets' tests marked slow as well, which the default run leaves out
        done = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                               "-m", "", *args], cwd=repo, env=env, capture_output=True,
                              timeout=timeout)
        outcome = "survived" if done.returncode == 0 else "killed"
    except subprocess.TimeoutExpired:
        outcome = "timeout"
    return outcome, time.perf_counter() - start


def _prune(cache: Path, keep: set[str]) -> None:
    """Drop the numba cache folders of mutated sources (one per mutant otherwise)."""
    for folder in cache.glob("kiteguard-*"):
        if folder.name not in keep:
            shutil.rmtree(folder, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modules", nargs="+", choices=sorted(TARGETS), default=list(TARGETS))
    parser.add_argument("--max-mutants", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sites", type=int, nargs="+", default=None,
                        help="only these site numbers (as printed), of one module: re-check "
                             "survivors after adding tests")
    parser.add_argument("--out", type=Path, default=Path("mutation.json"))
    args = parser.parse_args()
    results: list[Mutant] = []
    with tempfile.TemporaryDirectory(prefix="kiteguard-mutation-") as tmp:
        root = Path(tmp)
        repo, site = scratch_copy(root)
        cache = root / "numba"
        env = {k: v for k, v in os.environ.items()
               if k not in ("NUMBA_CACHE_DIR", "KITEGUARD_NUMBA_CACHE_BASE")}
        env.update(PYTHONPATH=str(site), NUMBA_CACHE_DIR=str(cache),
                   KITEGUARD_FMU_DIR=str(root / "fmus"))
        for name in args.modules:
            path, tests = TARGETS[name]
            original = (repo / path).read_text()
            (repo / path).write_text(ast.unparse(ast.parse(original)))  # as mutants are written
            outcome, baseline = run_tests(repo, env, tests, timeout=1800)
            if outcome != "survived":
                raise SystemExit(f"{name}: the tests fail on the unmutated sources")
            keep = {f.name for f in cache.glob("kiteguard-*")}
            n_sites = len(_sites(ast.parse(original)))
            chosen = sorted(random.Random(f"{args.seed}-{name}").sample(
                range(n_sites), min(args.max_mutants, n_sites)))
            if args.sites is not None:
                if len(args.modules) != 1:
                    raise SystemExit("--sites needs exactly one module")
                chosen = sorted(args.sites)
            print(f"{name}: {path}, {n_sites} sites, {len(chosen)} mutants, "
                  f"tests {baseline:.0f} s unmutated", flush=True)
            try:
                for index in chosen:
                    text, line, change = mutated_source(original, index)
                    (repo / path).write_text(text)
                    mutant = Mutant(name, index, line, change)
                    mutant.outcome, mutant.seconds = run_tests(repo, env, tests,
                                                               timeout=3 * baseline + 60)
                    _prune(cache, keep)
                    results.append(mutant)
                    print(f"  {path}:{line} {change}: {mutant.outcome} "
                          f"({mutant.seconds:.0f} s)", flush=True)
            finally:
                (repo / path).write_text(original)
    print("\nmodule     killed / mutants  score")
    summary = {}
    for name in args.modules:
        mine = [m for m in results if m.module == name]
        killed = sum(m.outcome != "survived" for m in mine)
        summary[name] = {"file": TARGETS[name][0], "mutants": len(mine), "killed": killed,
                         "score": killed / len(mine) if mine else None}
        print(f"{name:10s} {killed:6d} / {len(mine):<7d}  {killed / max(len(mine), 1):.0%}")
    survivors = [m for m in results if m.outcome == "survived"]
    print("\nsurvivors:" if survivors else "\nno survivors")
    for m in survivors:
        print(f"  {TARGETS[m.module][0]}:{m.line} {m.change} (site {m.index})")
    args.out.write_text(json.dumps({"seed": args.seed, "max_mutants": args.max_mutants,
                                    "summary": summary,
                                    "mutants": [asdict(m) for m in results]}, indent=1))


if __name__ == "__main__":
    main()
