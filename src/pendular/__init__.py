"""pendular: capillary-bridge liquid transport in wet granular beds with contact angle hysteresis.

Importing the package has no side effects: no logging configuration, no numpy
error-state changes, no compilation. Numba kernels compile (or load from the
on-disk cache) on first call.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from pendular.errors import ConfigError, DomainError, NoSolutionError, PendularError

try:
    __version__ = _version("pendular")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "PendularError", "DomainError", "NoSolutionError", "ConfigError"]
