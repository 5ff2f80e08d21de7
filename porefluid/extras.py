"""Optional dependencies (setup.cfg's extras): import them on first use, or say what to install.

``[xarray]`` (xarray, h5netcdf) for :func:`porefluid.open_result`; ``[dask]``
(dask[distributed]) for :class:`porefluid.studies.executors.DaskExecutor`.
The core install (``pip install .``) needs neither.
"""

from __future__ import annotations

import importlib

__all__ = ["MissingExtraError", "require"]


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


def require(modules: tuple[str, ...], extra: str, purpose: str):
    """Import ``modules`` and return the first; raise :class:`MissingExtraError` naming ``extra``."""
    imported = []
    for name in modules:
        try:
            imported.append(importlib.import_module(name))
        except ImportError as exc:
            missing = exc.name or name
            raise MissingExtraError(f"{purpose} needs {' and '.join(modules)} ({missing} is not installed): "
                                    f"pip install 'porefluid[{extra}]'") from None
    return imported[0]
