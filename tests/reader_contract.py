"""The conformance checks every reader passes (used by each format's tests).

``check_reader(path, tmp_path, **open_kwargs)`` opens a source and checks: the frame count and
``len``; negative indices, slices and lists of indices; iteration giving the same frames; each
frame a new Snapshot with unique ids; an exact round trip of every frame through the native HDF5
format (arrays and every formula's stress); a clear error for a frame that does not exist.
Returns the list of frames for format-specific checks.
"""

import numpy as np
import pytest

import stressgrid as sg

ARRAYS = ("ids", "x", "v", "w", "mass", "semi", "contact_i", "contact_j", "contact_point",
          "contact_force", "wall_i", "wall_point", "wall_force", "gravity")


def same_snapshot(a, b):
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("data_acceleration", "data_angular_acceleration", "rot"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)


def same_stresses(a, b, tol):
    """Every formula's stress (derived kinematics) of ``a`` equals ``b``'s, to ``tol`` of the
    largest component."""
    for name in sg.FORMULAS:
        ours = sg.stress(a, name, kinematics="derived")
        ref = sg.stress(b, name, kinematics="derived")
        np.testing.assert_allclose(ours, ref, rtol=0, atol=tol * np.abs(ref).max(),
                                   err_msg=name)


def check_reader(path, tmp_path, n_frames=None, **kwargs):
    with sg.open(path, **kwargs) as reader:
        n = len(reader)
        assert n == reader.n_frames >= 1
        if n_frames is not None:
            assert n == n_frames
        frames = list(reader)
        assert len(frames) == n
        assert all(isinstance(f, sg.Snapshot) for f in frames)
        assert reader[0] is not reader[0]                      # a new Snapshot each time
        same_snapshot(reader[-1], frames[-1])
        assert len(reader[::2]) == len(range(n)[::2])
        same_snapshot(reader[[n - 1]][0], frames[-1])
        sub = reader[1:]
        assert len(sub) == n - 1
        with pytest.raises(sg.InputError, match=f"frame {n} does not exist"):
            reader[n]
    for f in frames:
        assert len(np.unique(f.ids)) == f.n_particles
    out = tmp_path / "roundtrip.h5"
    sg.write(out, frames, overwrite=True)
    with sg.open(out) as back:
        assert len(back) == n
        for a, b in zip(frames, back):
            same_snapshot(a, b)
            for name in ("bagi", "weber", "drescher"):
                np.testing.assert_array_equal(sg.stress(a, name), sg.stress(b, name))
    return frames
