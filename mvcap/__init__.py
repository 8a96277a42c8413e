"""mvcap: multi-camera video to SMPL bodies.

``mvcap.__version__`` is read from the installed package's metadata when first asked for (importlib.metadata
costs tens of milliseconds, which ``mvcap COMMAND --help`` does not pay).
"""

from mvcap.errors import MvcapInputError

__all__ = ["MvcapInputError", "__version__"]


def __getattr__(name: str):
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("mvcap")
        except PackageNotFoundError:  # running from a source tree without install
            value = "0.0.0+source"
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module 'mvcap' has no attribute {name!r}")
