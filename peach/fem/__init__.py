"""Small vectorised finite-element core: P1 triangles in 2D, neo-Hookean plane stress,
penalty contact with a rigid circle, fixed-pattern assembly and banded Newton solves."""

from .assembly import Assembler
from .bending import (
    clamped_bending_matrix,
    cotan_laplacian,
    mixed_voronoi_areas,
    plate_rigidity,
)
from .contact import CircleContact, composite_gauss, point_in_polygon, segment_distance
from .membrane3d import SVKMembrane
from .mesh import boundary_edges, disk_mesh, trapezoid_mesh
from .neohookean import NeoHookean, lame_plane_stress, shape_gradients
from .p2 import edge_load_p1, edge_load_p2, p2_boundary_edges, p2_mesh, p2_shape, quadrature
from .sheet import SheetProblem, SquareSheet, square_sheet
from .solver import BandedCholesky, ConvergenceError, IndentationProblem, NewtonResult, newton
from .sparse_pattern import FixedPattern, element_dofs, element_pairs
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
    "FixedPattern",
    "SVKMembrane",
    "SheetProblem",
    "SquareSheet",
    "clamped_bending_matrix",
    "cotan_laplacian",
    "element_pairs",
    "mixed_voronoi_areas",
    "plate_rigidity",
    "square_sheet",
]
