"""The optional parts of basrelief and the pip extra that installs each.

``pip install basrelief`` holds what ``make``, ``mesh``, ``render``, ``reverse``, ``shape`` and ``train`` need;
the web page, the Dask batch and the 3MF format take an extra (pyproject.toml). A door that needs one checks
for it first (:func:`require`), so that a missing package is one line naming the extra to install, not an
``ImportError`` from deep inside a library.
"""

from __future__ import annotations

import importlib.util

from .errors import BasReliefError

# extra -> (the modules it provides (any one of a tuple will do), the distribution that installs each)
EXTRAS: dict[str, tuple[tuple[tuple[str, ...], str], ...]] = {
    "web": ((("fastapi",), "fastapi"), (("uvicorn",), "uvicorn"),
            (("python_multipart", "multipart"), "python-multipart")),
    "batch": ((("dask",), "dask"), (("distributed",), "distributed")),
    "formats": ((("lxml",), "lxml"),),
}


class MissingExtraError(BasReliefError):
    """An optional part of basrelief was asked for but its packages are not installed."""


def _found(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package missing, or a module without a spec
        return False


def missing(extra: str) -> list[str]:
    """The distributions of ``extra`` that are not installed (their modules cannot be found)."""
    return [dist for modules, dist in EXTRAS[extra] if not any(_found(m) for m in modules)]


def install_hint(extra: str) -> str:
    return f"pip install 'basrelief[{extra}]'"


def message(extra: str, what: str, absent: list[str] | None = None) -> str:
    absent = missing(extra) if absent is None else absent
    names = ", ".join(absent[:-1]) + " and " + absent[-1] if len(absent) > 1 else absent[0]
    return f"{what} needs {names}, which {'are' if len(absent) > 1 else 'is'} not installed: {install_hint(extra)}"


def require(extra: str, what: str, error: type[BasReliefError] = MissingExtraError) -> None:
    """Raise ``error`` naming the extra to install when a package of ``extra`` is missing; ``what`` is the
    part that needs it (``"basrelief serve"``)."""
    absent = missing(extra)
    if absent:
        raise error(message(extra, what, absent))
