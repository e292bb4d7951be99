"""stressgrid: average Cauchy stress of granular assemblies from DEM particle and contact data.

The seven formulas of the contract (Weber, Drescher, Bagi, De Saxcé, Nicot and the modified
Nicot and De Saxcé) over a region or every cell of a grid, their relative asymmetry index, and
grid-resolution sweeps.
"""

from . import examples
from .coarse import CGField, CGMesh, CGSums, cg_sums, coarse_grain, coarse_grain_frames
from .compute import (compare, default_region, grid_stress, kinetic_stress, particle_stress,
                      series, stress, sweep)
from .diagnostics import self_checks
from .errors import ArgumentTypeError, InputError, ReadError, StressgridError, UnknownFormatError
from .field import COMPONENTS, StressField
from .formulas import ADDITIVE, FORMULAS
from .geometry import Box, Grid, Region, min_image, quaternion_to_matrix
from .io import FrameWriter, formats, open, read, register_reader, write
from .kinematics import kinematics
from .measures import (asymmetry, deviatoric_stress, k0, mean_stress, principal, rai, skew,
                       symmetric)
from .snapshot import Snapshot
from .stream import FrameStream
from .sums import PartialSums, partial_sums
from .threads import get_threads, set_threads, threads
from .walls import box_planes, infer_walls

__version__ = "0.1.0"

__all__ = [
    "Snapshot", "Box", "Region", "Grid", "StressField", "PartialSums", "FORMULAS", "ADDITIVE",
    "COMPONENTS", "stress", "kinetic_stress", "grid_stress", "compare", "sweep", "series", "partial_sums", "rai",
    "asymmetry", "principal", "mean_stress", "deviatoric_stress", "k0", "symmetric", "skew",
    "kinematics", "self_checks", "particle_stress", "default_region", "examples", "InputError", "ReadError",
    "StressgridError", "UnknownFormatError", "ArgumentTypeError", "infer_walls", "box_planes", "read", "open", "write", "FrameWriter", "formats", "register_reader", "__version__",
    "threads", "set_threads", "coarse_grain", "coarse_grain_frames", "cg_sums", "CGField",
    "CGMesh", "CGSums", "get_threads", "FrameStream", "min_image", "quaternion_to_matrix",
]
