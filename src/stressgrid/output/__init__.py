"""Outputs: VTK files (:mod:`.vtk`), figures (:mod:`.plots`) and safe file creation
(:mod:`.files`: temporary name, then an atomic publish that never overwrites unless told to)."""

from .files import OutputExistsError, atomic_output, check_target, check_targets

__all__ = ["OutputExistsError", "atomic_output", "check_target", "check_targets"]
