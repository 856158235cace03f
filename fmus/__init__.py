"""Component sources of the co-simulation: one sub-package per role.

Each sub-package holds a plain, importable model module (``model.py``) and a
thin pythonfmu slave (``slave.py``) that exposes the model under its role's
contract (``roles/<role>.json``). Code in this package uses relative imports
only, because the FMU build bundles it under a content-hashed package name.
The roles themselves are the contract files in ``roles/``.

Importing the package points numba's cache at a folder keyed on the package's
sources (:mod:`.numba_cache`), before any kernel is defined.
"""

from .numba_cache import use_keyed_cache

use_keyed_cache()
