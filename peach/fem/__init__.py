"""Small vectorised finite-element core: P1 triangles in 2D, neo-Hookean plane stress,
penalty contact with a rigid circle, fixed-pattern assembly and banded Newton solves."""

from .assembly import Assembler, element_dofs
from .contact import CircleContact, composite_gauss, point_in_polygon, segment_distance
from .mesh import boundary_edges, disk_mesh, trapezoid_mesh
from .neohookean import NeoHookean, lame_plane_stress, shape_gradients
from .solver import BandedCholesky, ConvergenceError, IndentationProblem, NewtonResult, newton

__all__ = [
    "Assembler",
    "BandedCholesky",
    "CircleContact",
    "ConvergenceError",
    "IndentationProblem",
    "NeoHookean",
    "NewtonResult",
    "boundary_edges",
    "composite_gauss",
    "disk_mesh",
    "element_dofs",
    "lame_plane_stress",
    "newton",
    "point_in_polygon",
    "segment_distance",
    "shape_gradients",
    "trapezoid_mesh",
]
