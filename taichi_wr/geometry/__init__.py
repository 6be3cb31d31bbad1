"""Static multi-point contact geometry (Ren, Iwnicki & Xie 2011, sections 2-4).

Public surface: :func:`solve_static` (rigid geometry with the roll iteration),
:func:`solve_at_pose` (contacts at given poses and rail displacements, as in a dynamics step),
:class:`StaticContactResult`, :class:`ContactOptions`, :func:`static_penetration`. Kernels live in ``_kernels`` (Taichi) and ``reference`` (NumPy).
"""

from taichi_wr.geometry._common import MAX_CONTACTS as MAX_CONTACTS
from taichi_wr.geometry._common import ContactOptions as ContactOptions
from taichi_wr.geometry._common import static_penetration as static_penetration
from taichi_wr.geometry.api import CSV_COLUMNS as CSV_COLUMNS
from taichi_wr.geometry.api import StaticContactResult as StaticContactResult
from taichi_wr.geometry.api import solve_at_pose as solve_at_pose
from taichi_wr.geometry.api import solve_static as solve_static

__all__ = [
    "CSV_COLUMNS",
    "MAX_CONTACTS",
    "ContactOptions",
    "StaticContactResult",
    "solve_at_pose",
    "solve_static",
    "static_penetration",
]
