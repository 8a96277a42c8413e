"""mvcap: multi-camera video to SMPL bodies."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mvcap")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+source"

from mvcap.errors import MvcapInputError

__all__ = ["MvcapInputError", "__version__"]
