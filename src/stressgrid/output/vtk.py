"""VTK output through pyvista, for ParaView: a StressField as ImageData (``.vti``), particles as
PolyData points (``.vtp``) and contacts as PolyData lines (``.vtp``). Every writer refuses to
overwrite an existing file unless told to, and writes a temporary file that it then renames."""

from __future__ import annotations

import numpy as np

from ..field import COMPONENTS
from ..measures import deviatoric_stress, mean_stress
from .files import atomic_output, check_target


def _target(path, suffix, overwrite):
    return check_target(path, overwrite, suffixes=(suffix,))


def _save(mesh, p, overwrite):
    with atomic_output(p, overwrite) as tmp:
        mesh.save(tmp)
    return p


def field_to_image(field):
    """A pyvista.ImageData whose cells are the grid's cells, with the field as cell data:
    the tensor, its 9 components, mean stress p, deviatoric q, RAI, count, solid fraction and
    coordination."""
    import pyvista as pv

    grid = field.grid
    img = pv.ImageData(dimensions=np.asarray(grid.shape) + 1, spacing=grid.spacing,
                       origin=grid.lo)
    ncell = field.sigma[..., 0, 0].size

    def cells(a):  # (nx, ny, nz, ...) -> VTK order (x fastest)
        a = np.asarray(a)
        out = a.reshape(a.shape[:3] + (-1,)).transpose(2, 1, 0, 3).reshape(ncell, -1)
        return out[:, 0] if out.shape[1] == 1 else out     # one cell keeps its 9 components

    img.cell_data[f"sigma_{field.formula}"] = cells(field.sigma.reshape(field.shape + (9,)))
    for k, name in enumerate(COMPONENTS):
        img.cell_data[f"s_{name}"] = cells(field.sigma[..., k // 3, k % 3])
    img.cell_data["p"] = cells(mean_stress(field.sigma))
    img.cell_data["q"] = cells(deviatoric_stress(field.sigma))
    img.cell_data["rai"] = cells(np.nan_to_num(field.rai(), posinf=-1.0))
    img.cell_data["count"] = cells(field.count)
    img.cell_data["solid_fraction"] = cells(field.solid_fraction)
    img.cell_data["coordination"] = cells(np.nan_to_num(field.coordination))
    # principal stresses of the symmetric part, largest (most tensile) first, and their axes
    sym = 0.5 * (field.sigma + np.swapaxes(field.sigma, -1, -2))
    values, vectors = np.linalg.eigh(sym.reshape(-1, 3, 3))
    values, vectors = values[:, ::-1], vectors[:, :, ::-1]
    shape = field.shape
    img.cell_data["principal_stress"] = cells(values.reshape(shape + (3,)))
    for k in range(3):
        img.cell_data[f"principal_direction_{k + 1}"] = cells(
            vectors[:, :, k].reshape(shape + (3,)))
    img.field_data["formula"] = [field.formula]
    img.field_data["units"] = ["Pa"]
    img.field_data["convention"] = ["tension positive; sigma_ij: force component i on the face "
                                    "normal to j (force index first); cell data per grid cell"]
    return img


def write_field(field, path, overwrite=False):
    """Write a StressField as ``.vti`` (empty cells hold zeros and count 0; RAI -1 where inf)."""
    p = _target(path, ".vti", overwrite)
    return _save(field_to_image(field), p, overwrite)


def particles_to_polydata(snap, stress=None):
    """Particles as points with id, radius or semi-axes (and quaternion), velocity, angular
    velocity, mass and, when ``stress`` (an (n, 3, 3) array, e.g.
    :func:`stressgrid.particle_stress`) is given, each particle's stress (9 components, its zz
    component and its mean stress p)."""
    import pyvista as pv

    poly = pv.PolyData(np.ascontiguousarray(snap.x))
    poly.point_data["id"] = snap.ids
    if snap.is_sphere:
        poly.point_data["radius"] = snap.semi[:, 0]
    else:
        poly.point_data["semi_axes"] = snap.semi
        if snap.quat is not None:
            poly.point_data["quaternion"] = snap.quat
    poly.point_data["velocity"] = snap.v
    poly.point_data["angular_velocity"] = snap.w
    poly.point_data["mass"] = snap.mass
    if stress is not None:
        ps = np.asarray(stress, dtype=np.float64).reshape(-1, 3, 3)
        poly.point_data["bagi_stress"] = ps.reshape(-1, 9)
        poly.point_data["bagi_s_zz"] = ps[:, 2, 2]
        poly.point_data["bagi_p"] = mean_stress(ps)
    return poly


def _force_lines(start, end, force):
    """Lines from ``start`` to ``end`` (n, 3 each) with the force on the start's particle, its
    magnitude and its part along the line (> 0: compressive) as cell data."""
    import pyvista as pv

    n = len(start)
    pts = np.empty((2 * n, 3))
    pts[0::2] = start
    pts[1::2] = end
    lines = np.column_stack([np.full(n, 2), 2 * np.arange(n), 2 * np.arange(n) + 1]).ravel()
    poly = pv.PolyData(pts, lines=lines)
    along = end - start
    unit = along / np.maximum(np.linalg.norm(along, axis=1), 1e-300)[:, None]
    poly.cell_data["force"] = force
    poly.cell_data["force_magnitude"] = np.linalg.norm(force, axis=1)
    poly.cell_data["normal_force"] = -np.einsum("ni,ni->n", force, unit)
    return poly


def contacts_to_polydata(snap):
    """Particle–particle contacts as lines from centroid i to centroid j (minimum image), with
    the force on i, its magnitude and its normal part as cell data."""
    xi = snap.x[snap.contact_i]
    poly = _force_lines(xi, xi + snap.min_image(snap.x[snap.contact_j] - xi), snap.contact_force)
    poly.cell_data["i"] = snap.ids[snap.contact_i]
    poly.cell_data["j"] = snap.ids[snap.contact_j]
    return poly


def wall_contacts_to_polydata(snap):
    """Wall contacts as lines from each particle's centre to its contact point, with the force
    on the particle (``force``, ``force_magnitude``; ``normal_force`` along the line, > 0
    compressive), the particle id and the wall (an integer code; ``wall_names`` in the field
    data gives each code's label)."""
    xi = snap.x[snap.wall_i]
    poly = _force_lines(xi, xi + snap.min_image(snap.wall_point - xi), snap.wall_force)
    poly.cell_data["i"] = snap.ids[snap.wall_i]
    labels = [str(v) for v in np.asarray(snap.wall_label, dtype=object)]
    names = sorted(set(labels), key=lambda v: (len(v), v))
    code = {name: k for k, name in enumerate(names)}
    poly.cell_data["wall"] = np.array([code[v] for v in labels], dtype=np.int64)
    poly.field_data["wall_names"] = np.array(names if names else [""], dtype=str)
    return poly


def write_wall_contacts(snap, path, overwrite=False):
    p = _target(path, ".vtp", overwrite)
    return _save(wall_contacts_to_polydata(snap), p, overwrite)


def write_particles(snap, path, overwrite=False, stress=None):
    p = _target(path, ".vtp", overwrite)
    return _save(particles_to_polydata(snap, stress=stress), p, overwrite)


def write_contacts(snap, path, overwrite=False):
    p = _target(path, ".vtp", overwrite)
    return _save(contacts_to_polydata(snap), p, overwrite)


def write_pvd(entries, path, overwrite=False):
    """A ParaView collection (``.pvd``) of ``(time, file)`` or ``(time, file, part)`` entries
    (several parts of one time step are read together, e.g. particles, contacts and wall
    contacts), the files named relative to the collection's directory."""
    from pathlib import Path
    from xml.sax.saxutils import quoteattr

    p = _target(path, ".pvd", overwrite)
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for entry in entries:
        t, f = entry[0], entry[1]
        part = entry[2] if len(entry) > 2 else 0
        rel = Path(f).resolve().relative_to(p.resolve().parent)
        lines.append(f'    <DataSet timestep="{float(t)!r}" group="" part="{int(part)}" '
                     f'file={quoteattr(rel.as_posix())}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    with atomic_output(p, overwrite) as tmp:
        tmp.write_text("\n".join(lines))
    return p
