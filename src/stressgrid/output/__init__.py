"""Outputs: VTK files (:mod:`.vtk`), figures (:mod:`.plots`) and safe file creation
(:mod:`.files`: temporary name, then an atomic publish that never overwrites unless told to),
and the progress line of long work (:class:`Progress`: amount, rate and ETA on stderr)."""

from .._progress import Progress
from .files import OutputExistsError, atomic_output, check_target, check_targets, write_csv

__all__ = ["OutputExistsError", "atomic_output", "check_target", "check_targets", "write_csv",
           "Progress"]
