"""Package the components under ``fmus/`` as FMI 2.0 co-simulation FMUs.

Each FMU bundles the whole component package under a content-hashed name
(``kiteguard_fmus_<hash>``). All pythonfmu FMUs in one process share one
interpreter and one ``sys.modules``; with the hash in the name two FMUs can
only share a bundled module when its source is identical, and an FMU built
from other sources can never pick up this version's code (or the installed
``kiteguard``) by accident.

pythonfmu's binary needs libpython already in the process, so in each FMU it
sits behind kiteguard's loader (``orchestrator/fmu_loader.c``, compiled at
install): ``binaries/linux64/<model>.so`` is the loader, pythonfmu's binary is
``binaries/linux64/libpythonfmu-export.so`` next to it. In a host without
Python the loader starts the Python of ``$KITEGUARD_PYTHON`` or the ``python3``
on ``PATH``, which must import the modules ``resources/kiteguard_python.txt``
lists; nothing in an FMU names a path of the building machine.

Builds are cached: an output folder holds ``build-stamp.json`` with the
source hash, and nothing is rebuilt while the hash matches.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pythonfmu
from pythonfmu.builder import FmuBuilder

from kiteguard import fmus as fmus_package

from .registry import builtin_slave_class, roles

SOURCE_DIR = Path(fmus_package.__file__).resolve().parent
STAMP = "build-stamp.json"
PLATFORM = "linux64"  # the loader's platform, the only one the FMUs keep (see _add_loader)
PYTHONFMU_BINARY = "libpythonfmu-export.so"  # its name next to the loader (fmu_loader.c)
PYTHON_CONFIG = "kiteguard_python.txt"  # in resources/, read by the loader


def cache_dir() -> Path:
    """kiteguard's cache folder, ``$XDG_CACHE_HOME/kiteguard`` (``~/.cache/kiteguard``).

    It holds only what can be rebuilt: safe to delete at any time.
    """
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "kiteguard"


def default_fmu_dir() -> Path:
    """Where ``run`` builds and finds the built-in FMUs.

    ``$KITEGUARD_FMU_DIR`` if set, else ``<cache_dir()>/fmus``.
    """
    if os.environ.get("KITEGUARD_FMU_DIR"):
        return Path(os.environ["KITEGUARD_FMU_DIR"])
    return cache_dir() / "fmus"


def loader_binary() -> Path:
    """The compiled FMU loader (``orchestrator/fmu_loader.c``, built by ``pip install``)."""
    spec = importlib.util.find_spec("kiteguard.orchestrator._fmu_loader")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("kiteguard's FMU loader is not compiled: reinstall kiteguard "
                                "(pip install needs a C compiler)")
    return Path(spec.origin)


def runtime_modules(source_dir: Path = SOURCE_DIR) -> list[str]:
    """Top-level modules the component sources import beyond the standard library and the
    bundled pythonfmu: what the Python that runs an FMU must be able to import."""
    names: set[str] = set()
    for path in source_dir.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return sorted(names - set(sys.stdlib_module_names) - {"pythonfmu"})


def python_config() -> str:
    """``resources/kiteguard_python.txt``, read by the loader in hosts without Python.

    ``requires``: the modules (:func:`runtime_modules`) the Python it finds must import.
    It names no path of the building machine, so the FMU runs wherever such a Python is.
    """
    return f"requires {' '.join(runtime_modules())}\n"


def source_hash(source_dir: Path = SOURCE_DIR) -> str:
    """Hash of the component sources, this builder, the loader and pythonfmu's version
    (12 hex digits)."""
    digest = hashlib.sha256(pythonfmu.__version__.encode())
    digest.update(Path(__file__).read_bytes())
    digest.update(loader_binary().read_bytes())
    files = sorted(p for p in source_dir.rglob("*") if p.is_file()
                   and p.suffix in (".py", ".json") and "__pycache__" not in p.parts)
    for path in files:
        digest.update(str(path.relative_to(source_dir)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def fmu_path(role: str, out: Path) -> Path:
    """Path of the built-in FMU of ``role`` in build folder ``out``."""
    return Path(out) / f"kiteguard_{role}.fmu"


def build(out: Path | None = None, force: bool = False) -> dict[str, Path]:
    """Build every component FMU into ``out`` unless the sources are unchanged.

    Returns the FMU path per role.
    """
    out = Path(out) if out is not None else default_fmu_dir()
    out.mkdir(parents=True, exist_ok=True)
    current = source_hash()
    paths = {role: fmu_path(role, out) for role in roles()}
    stamp = out / STAMP
    if not force and stamp.is_file() and all(p.is_file() for p in paths.values()):
        if json.loads(stamp.read_text()).get("source_hash") == current:
            return paths
    # pythonfmu's builder imports and instantiates the slaves: keep that out of this process.
    subprocess.run([sys.executable, "-m", "kiteguard.orchestrator.build", str(out), current],
                   check=True)
    stamp.write_text(json.dumps({"source_hash": current, "pythonfmu": pythonfmu.__version__,
                                 "fmus": {r: p.name for r, p in paths.items()}}, indent=1))
    return paths


#: pythonfmu 0.7.0's binary looks the slave class up by re-running this script in the
#: module's namespace and then releases a *borrowed* reference to the module's
#: ``__dict__`` (``Py_DECREF(PyModule_GetDict(m))`` in ``findClass``). Each run of the
#: script adds the reference that is taken away, so the dict is never freed under the
#: module (which otherwise crashes the garbage collector later, at random).
_DICT_GUARD = ("# Balances pythonfmu 0.7.0's extra Py_DECREF of this module's __dict__.\n"
               "ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))")


#: All kiteguard FMUs of one source hash import the one ``PACKAGE`` (``kiteguard_fmus_<hash>``)
#: of one process's ``sys.modules``, from the extraction folder of the first FMU
#: instantiated. A host that removes that folder (``fmpy.simulate_fmu`` does after each run)
#: leaves the package's ``__path__`` and data paths pointing at nothing, and the next FMU's
#: modules are not found. The entry script then forgets the package, so that it is imported
#: from the FMU's own ``resources/`` (live instances keep the modules they hold).
_STALE_PACKAGE_GUARD = (
    "# The bundled package comes from another FMU's extraction folder, since removed:\n"
    "# import it again from this one (orchestrator/build.py).\n"
    "_package = sys.modules.get('PACKAGE')\n"
    "if _package is not None and not os.path.isfile(_package.__file__ or ''):\n"
    "    for _name in list(sys.modules):\n"
    "        if _name.split('.')[0] == 'PACKAGE':\n"
    "            del sys.modules[_name]")


def _build_all(out: Path, digest: str) -> None:
    """Build from a copy of the sources in ``<cache_dir()>/build/<hash>``.

    The builder instantiates each slave, which compiles its model's kernels; in a fixed
    folder per source hash numba's cache keeps them, so a rebuild of unchanged sources
    (another FMU folder, ``--force``) does not compile them again.
    """
    package = _build_sources(digest)
    for role in roles():
        _build_one(role, package, digest, fmu_path(role, out))


def _build_sources(digest: str) -> Path:
    """The bundled package ``kiteguard_fmus_<hash>``, copied once per source hash."""
    folder = cache_dir() / "build" / digest
    package = folder / f"kiteguard_fmus_{digest}"
    if not package.is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        scratch = Path(tempfile.mkdtemp(prefix=".copy-", dir=folder))
        shutil.copytree(SOURCE_DIR, scratch / package.name,
                        ignore=shutil.ignore_patterns("__pycache__"))
        try:
            os.rename(scratch / package.name, package)  # atomic: another build may have won
        except OSError:
            pass
        shutil.rmtree(scratch, ignore_errors=True)
    return package


def _build_one(role: str, package: Path, digest: str, dest: Path) -> None:
    slave_class = builtin_slave_class(role).__name__
    script = package.parent / f"kiteguard_{role}_{digest}.py"
    script.write_text(
        f'"""FMU entry point of the kiteguard {role} component."""\n\n'
        "import ctypes\n"
        "import os\n"
        "import sys\n\n"
        f"{_STALE_PACKAGE_GUARD.replace('PACKAGE', package.name)}\n\n"
        f"from {package.name}.{role}.slave import {slave_class}  # noqa: E402\n\n"
        f"{_DICT_GUARD}\n\n\n"
        f"class kiteguard_{role}({slave_class}):\n"
        f'    """kiteguard {role} (sources {digest})."""\n'
    )
    sys.path.insert(0, str(package.parent))
    built = FmuBuilder.build_FMU(script, dest=dest.parent, project_files=[package],
                                 needsExecutionTool="false")
    _add_loader(built, dest)
    if built != dest:
        built.unlink()


def _add_loader(built: Path, dest: Path) -> None:
    """Write ``dest``: the FMU ``built`` with the loader in front of pythonfmu's binary.

    pythonfmu's other binaries (``binaries/win64``) are left out: without the loader they
    would need Python in the host and skip its status and exit fixes, and they are untested.
    """
    binary = f"binaries/{PLATFORM}/{built.stem}.so"
    scratch = dest.with_name(f".{dest.name}.tmp")
    with zipfile.ZipFile(built) as src, zipfile.ZipFile(scratch, "w",
                                                        zipfile.ZIP_DEFLATED) as out:
        for item in src.infolist():
            if item.filename.startswith("binaries/") and not item.filename.startswith(
                    f"binaries/{PLATFORM}/"):
                continue
            data = src.read(item)
            if item.filename == binary:
                item.filename = f"binaries/{PLATFORM}/{PYTHONFMU_BINARY}"
            out.writestr(item, data)
        loader = zipfile.ZipInfo(binary, src.getinfo(binary).date_time)
        loader.external_attr = 0o755 << 16
        out.writestr(loader, loader_binary().read_bytes(), zipfile.ZIP_DEFLATED)
        out.writestr(f"resources/{PYTHON_CONFIG}", python_config(), zipfile.ZIP_DEFLATED)
    scratch.replace(dest)


if __name__ == "__main__":
    _build_all(Path(sys.argv[1]), sys.argv[2])
