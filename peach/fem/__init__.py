"""Small vectorised finite-element core: P1 triangles in 2D, neo-Hookean plane stress,
penalty contact with a rigid circle, fixed-pattern assembly and banded Newton solves."""

from .assembly import Assembler, element_dofs
from .contact import CircleContact, composite_gauss, point_in_polygon, segment_distance
from .mesh import boundary_edges, disk_mesh, trapezoid_mesh
from .neohookean import NeoHookean, lame_plane_stress, shape_gradients
from .p2 import edge_load_p1, edge_load_p2, p2_boundary_edges, p2_mesh, p2_shape, quadrature
from .solver import BandedCholesky, ConvergenceError, IndentationProblem, NewtonResult, newton
from .svk import StVenantKirchhoffP2, plane_stress_matrix
from .viscoelastic import KelvinVoigtP2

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
    "KelvinVoigtP2",
    "StVenantKirchhoffP2",
    "edge_load_p1",
    "edge_load_p2",
    "p2_boundary_edges",
    "p2_mesh",
    "p2_shape",
    "plane_stress_matrix",
    "quadrature",
]
