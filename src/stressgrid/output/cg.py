"""Outputs of coarse-grained fields: VTK ImageData (``.vti``, point data at the mesh points),
tables (``.csv``/``.parquet``) and figures (a depth profile, or a slice of a 2-D or 3-D mesh)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..field import COMPONENTS
from .files import atomic_output, check_target, write_csv
from .plots import _figure, _save_figure

AXES = "xyz"
QUANTITIES = ("density", "solid_fraction", "number_density", "coordination")


def cg_to_image(field):
    """A pyvista.ImageData with one point per mesh point: density, solid fraction,
    coordination, velocity, traction, and the total, contact and kinetic stress tensors."""
    import pyvista as pv

    mesh = field.mesh
    if mesh.points is not None:
        raise InputError("VTK: a field on given points has no mesh (write a table instead)")
    h = np.where(mesh.kept, mesh.spacing, 1.0)
    origin = np.where(mesh.kept, mesh.lo + 0.5 * mesh.spacing, 0.5 * (mesh.lo + mesh.hi))
    img = pv.ImageData(dimensions=mesh.shape, spacing=h, origin=origin)
    n = mesh.n_points

    def pts(a):     # (nx, ny, nz, ...) -> VTK order (x fastest)
        a = np.asarray(a)
        return a.reshape(mesh.shape + (-1,)).transpose(2, 1, 0, 3).reshape(n, -1).squeeze()

    for name in QUANTITIES:
        img.point_data[name] = pts(np.nan_to_num(getattr(field, name)))
    img.point_data["velocity"] = pts(np.nan_to_num(field.velocity))
    img.point_data["traction"] = pts(field.traction)
    for name in ("stress", "contact_stress", "kinetic_stress"):
        img.point_data[name] = pts(getattr(field, name).reshape(mesh.shape + (9,)))
    for k, comp in enumerate(COMPONENTS):
        img.point_data[f"s_{comp}"] = pts(field.stress[..., k // 3, k % 3])
    img.field_data["kernel"] = [f"{field.kernel}, width {field.width:g} m, cutoff "
                                f"{field.cutoff:g} m, dims {field.dims}"]
    img.field_data["convention"] = ["tension positive; sigma_ij: force component i on the face "
                                    "normal to j; point data at the mesh points"]
    return img


def write_cg(field, path, overwrite=False):
    """``.vti`` (the mesh's points), ``.csv`` or ``.parquet`` (one row per point)."""
    p = check_target(path, overwrite, suffixes=(".vti", ".csv", ".parquet"))
    suffix = p.suffix.lower()
    if suffix == ".vti":
        with atomic_output(p, overwrite) as tmp:
            cg_to_image(field).save(tmp)
    elif suffix == ".csv":
        write_csv(field.profile(), p, overwrite)
    else:
        with atomic_output(p, overwrite) as tmp:
            field.profile().to_parquet(tmp, index=False)
    return p


def _values(field, quantity):
    if quantity in QUANTITIES:
        return getattr(field, quantity), quantity, 1.0
    kind, _, comp = quantity.partition("_")
    tensors = {"s": "stress", "c": "contact_stress", "k": "kinetic_stress"}
    if kind in tensors and comp in COMPONENTS:
        k = COMPONENTS.index(comp)
        return getattr(field, tensors[kind])[..., k // 3, k % 3] / 1e3, \
            f"{tensors[kind].replace('_', ' ')} σ_{comp} [kPa]", 1e3
    raise InputError(f"quantity: got {quantity!r}, expected one of {', '.join(QUANTITIES)}, "
                     f"or s_, c_ or k_ with a component (s_zz: the total stress)")


def plot_cg(field, path, quantity="s_zz", slice_=None, overwrite=False, title=None):
    """A profile (one kept axis: the quantity against it) or a map (two or three kept axes: a
    slice ``AXIS=VALUE`` through the mesh, by default through the middle of the third axis),
    with a colour bar."""
    p = check_target(path, overwrite, suffixes=(".png",))
    mesh = field.mesh
    if mesh.points is not None:
        raise InputError("plot: a field on given points has no mesh")
    values, label, _ = _values(field, quantity)
    kept = [a for a in range(3) if mesh.kept[a]]
    plt = _figure()
    xyz = mesh.coordinates
    ttl = title or f"{field.kernel} kernel, width {field.width:g} m"
    if len(kept) == 1:
        a = kept[0]
        fig, ax = plt.subplots(figsize=(4.8, 5.2))
        ax.plot(values.reshape(-1), xyz[..., a].reshape(-1), lw=1.5)
        ax.set_xlabel(label)
        ax.set_ylabel(f"{AXES[a]} [m]")
        ax.grid(alpha=0.3)
        ax.set_title(ttl, fontsize=9)
        return _save_figure(fig, p, overwrite, dpi=130, bbox_inches="tight")
    if len(kept) < 2:
        raise InputError("plot: dims '0' gives one value, nothing to draw")
    if len(kept) == 3:
        axis_name, _, val = (slice_ or "y").partition("=")
        if axis_name not in AXES:
            raise InputError(f"--slice: got {slice_!r}, expected AXIS=VALUE (x, y or z)")
        axis = AXES.index(axis_name)
        coord = 0.5 * (mesh.lo[axis] + mesh.hi[axis]) if not val else float(val)
        idx = int(np.clip((coord - mesh.lo[axis]) // mesh.spacing[axis], 0,
                          mesh.shape[axis] - 1))
        values = np.take(values, idx, axis=axis)
        at = xyz[(slice(None),) * axis + (idx,)][..., axis].flat[0]
        others = [a for a in range(3) if a != axis]
        ttl += f", {AXES[axis]} = {at:.4g} m (mesh points)"
    else:
        others = kept
        values = values.reshape([mesh.shape[a] for a in kept])
    e = [mesh.lo[a] + np.arange(mesh.shape[a] + 1) * mesh.spacing[a] for a in others]
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    im = ax.pcolormesh(e[0], e[1], np.asarray(values).T, cmap="viridis", shading="flat")
    cb = fig.colorbar(im, ax=ax)
    cb.set_label(label)
    ax.set_xlabel(f"{AXES[others[0]]} [m]")
    ax.set_ylabel(f"{AXES[others[1]]} [m]")
    ax.set_aspect("equal")
    ax.set_title(ttl, fontsize=9)
    return _save_figure(fig, p, overwrite, dpi=130, bbox_inches="tight")
