"""taichi_wr: wheel-rail multi-point contact and vehicle-track dynamics with batched Taichi kernels.

Importing this package is cheap and does not start Taichi; see :mod:`taichi_wr._runtime`.
"""

from taichi_wr._runtime import init as init
from taichi_wr.errors import ConfigError as ConfigError
from taichi_wr.errors import ProfileError as ProfileError
from taichi_wr.errors import SolverError as SolverError
from taichi_wr.errors import TaichiWRError as TaichiWRError

__version__ = "0.1.0"

__all__ = ["ConfigError", "ProfileError", "SolverError", "TaichiWRError", "__version__", "init"]
