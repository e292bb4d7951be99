"""Figures (matplotlib, off-screen): stress slices and grid-resolution sweeps."""

from __future__ import annotations


import numpy as np

from ..errors import InputError
from ..field import COMPONENTS
from .files import atomic_output, check_target

AXES = "xyz"


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _check_out(path, overwrite):
    return check_target(path, overwrite, suffixes=(".png",))


def _save_figure(fig, p, overwrite, **kw):
    """Save a figure as a PNG through a temporary file (never a half figure under ``p``)."""
    plt = _figure()
    try:
        with atomic_output(p, overwrite) as tmp:
            fig.savefig(tmp, format="png", **kw)
    finally:
        plt.close(fig)
    return p


def parse_slice(text: str, grid):
    """'y=0.015' or 'y' (the middle) -> (axis, index of the cell layer, coordinate)."""
    axis_name, _, value = text.partition("=")
    axis_name = axis_name.strip().lower()
    if axis_name not in AXES:
        raise InputError(f"--slice: got {text!r}, expected AXIS=VALUE with AXIS one of x, y, z")
    axis = AXES.index(axis_name)
    if value.strip() == "":
        coord = 0.5 * (grid.lo[axis] + grid.hi[axis])
    else:
        try:
            coord = float(value)
        except ValueError:
            raise InputError(f"--slice: {value!r} is not a number") from None
    if not grid.lo[axis] <= coord <= grid.hi[axis]:
        raise InputError(f"--slice: {axis_name}={coord} is outside the grid "
                         f"({grid.lo[axis]:.6g} .. {grid.hi[axis]:.6g})")
    h = grid.spacing[axis]
    idx = min(int((coord - grid.lo[axis]) // h), grid.shape[axis] - 1)
    return axis, idx, coord


def slice_range(field, component="zz", slice_="y"):
    """``(lo, hi)`` in Pa of one stress component over the cells of a slice that hold
    particles (what :func:`plot_slice` shows); None when no cell of the slice has a value."""
    axis, idx, _ = parse_slice(slice_, field.grid)
    values = np.take(field.component(component), idx, axis=axis)
    values = values[(np.take(field.count, idx, axis=axis) > 0) & np.isfinite(values)]
    if values.size == 0:
        return None
    return float(values.min()), float(values.max())


def plot_slice(field, path, component="zz", slice_="y", style="contour", overwrite=False,
               title=None, vmin=None, vmax=None):
    """A slice of one stress component through the grid, in kPa, with a colour bar; ``vmin``
    and ``vmax`` (Pa) fix the colour scale (one scale for every image of a movie)."""
    if component not in COMPONENTS:
        raise InputError(f"component: got {component!r}, expected one of {', '.join(COMPONENTS)}")
    p = _check_out(path, overwrite)
    plt = _figure()
    axis, idx, coord = parse_slice(slice_, field.grid)
    values = np.take(field.component(component), idx, axis=axis) / 1e3
    count = np.take(field.count, idx, axis=axis)
    values = np.where(count > 0, values, np.nan)
    others = [a for a in range(3) if a != axis]
    e0, e1 = field.grid.edges(others[0]), field.grid.edges(others[1])
    c0 = 0.5 * (e0[1:] + e0[:-1])
    c1 = 0.5 * (e1[1:] + e1[:-1])
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    aspect = (e1[-1] - e1[0]) / (e0[-1] - e0[0])
    fig, ax = plt.subplots(figsize=(6.4, min(max(2.8, 5.0 * aspect + 1.2), 9.0)))
    lo = np.nanmin(values) if vmin is None else vmin / 1e3
    hi = np.nanmax(values) if vmax is None else vmax / 1e3
    if (vmin is not None or vmax is not None) and not lo < hi:
        raise InputError(f"vmin, vmax: got {lo * 1e3:g} and {hi * 1e3:g} Pa, expected vmin < "
                         f"vmax")
    if style == "zebra":
        levels = np.linspace(lo, hi, 13)
        mesh = ax.contourf(c0, c1, np.clip(values, lo, hi).T, levels=levels, cmap="Greys")
    elif style == "contour":
        mesh = ax.pcolormesh(e0, e1, values.T, cmap="viridis", shading="flat",
                             vmin=None if vmin is None else lo, vmax=None if vmax is None else hi)
        if min(values.shape) >= 2 and np.isfinite(values).sum() > 3:
            cs = ax.contour(c0, c1, values.T, levels=8, colors="white", linewidths=0.8, linestyles="solid")
            ax.clabel(cs, fmt="%.2g", fontsize=7)
    else:
        raise InputError(f"style: got {style!r}, expected contour or zebra")
    cax = make_axes_locatable(ax).append_axes("right", size="5%", pad=0.1)
    cbar = fig.colorbar(mesh, cax=cax)
    cbar.set_label(f"σ_{component} [kPa] (tension positive)")
    ax.set_xlabel(f"{AXES[others[0]]} [m]")
    ax.set_ylabel(f"{AXES[others[1]]} [m]")
    ax.set_aspect("equal")
    ax.set_title(title or f"{field.formula}: σ_{component} on {AXES[axis]} = {coord:.4g} m "
                          f"({'x'.join(map(str, field.shape))} grid)", fontsize=9)
    _save_figure(fig, p, overwrite, dpi=130, bbox_inches="tight")
    return p


def plot_sweep(table, path, components=("xx", "yy", "zz"), overwrite=False):
    """Stress at the probe against cell size, one line per component (the paper's Fig. 16)."""
    p = _check_out(path, overwrite)
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    for probe, sub in table.groupby("probe"):
        size = np.cbrt(sub["cell_dx"] * sub["cell_dy"] * sub["cell_dz"]) * 1e3
        for c in components:
            ax.plot(size, sub["s_" + c] / 1e3, marker="o",
                    label=f"σ_{c}" + (f" (probe {probe})" if table["probe"].nunique() > 1 else ""))
    ax.set_xlabel("cell size (cube root of cell volume) [mm]")
    ax.set_ylabel("stress [kPa] (tension positive)")
    ax.set_title(f"{table.attrs.get('formula', '')} stress at the probe against grid resolution",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save_figure(fig, p, overwrite, dpi=130)
    return p


def isosurface_range(field, component="zz"):
    """The values an isosurface of ``sigma_<component>`` can take (the field interpolated to
    the grid's points, as :func:`plot_isosurface` contours it): ``(lo, hi)`` in Pa."""
    from .vtk import field_to_image

    if component not in COMPONENTS:
        raise InputError(f"component: got {component!r}, expected one of {', '.join(COMPONENTS)}")
    values = field_to_image(field).cell_data_to_point_data().point_data[f"s_{component}"]
    return float(values.min()), float(values.max())


def plot_isosurface(field, path, value, component="zz", overwrite=False):
    """A 3-D view (pyvista, off-screen) of the surface where ``sigma_<component>`` equals
    ``value`` (Pa), over the grid's outline, coloured by height (its shape, e.g. a dome, reads
    from the colours). With several values (a sequence), the nested surfaces, each translucent
    and coloured by its stress, with one stress colour bar."""
    import os

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    from .vtk import field_to_image

    if component not in COMPONENTS:
        raise InputError(f"component: got {component!r}, expected one of {', '.join(COMPONENTS)}")
    p = _check_out(path, overwrite)
    img = field_to_image(field).cell_data_to_point_data()
    name = f"s_{component}"
    values = img.point_data[name]
    several = np.ndim(value) > 0
    levels = [float(v) for v in np.atleast_1d(value)]
    for v in levels:
        if not np.isfinite(v) or not values.min() <= v <= values.max():
            raise InputError(f"--isosurface: {v:g} Pa is outside the field's range of "
                             f"σ_{component} ({values.min():.4g} .. {values.max():.4g} Pa)")
    plotter = pv.Plotter(off_screen=True, window_size=(900, 750))
    plotter.add_mesh(img.outline(), color="black")
    bar = {"vertical": True, "position_x": 0.86, "position_y": 0.2}
    for v in levels:
        surface = img.contour([v], scalars=name)
        if not surface.n_points:
            continue
        if several:
            surface[f"sigma_{component} [Pa]"] = np.full(surface.n_points, v)
            plotter.add_mesh(surface, scalars=f"sigma_{component} [Pa]", cmap="viridis",
                             clim=(min(levels), max(levels)), opacity=0.45,
                             smooth_shading=True, scalar_bar_args={**bar, "fmt": "%.4g"})
        else:
            surface["z [m]"] = surface.points[:, 2]
            plotter.add_mesh(surface, scalars="z [m]", cmap="viridis", smooth_shading=True,
                             scalar_bar_args={**bar, "fmt": "%.4f"})
    shown = ", ".join(f"{v:g}" for v in levels)
    plotter.add_text(f"{field.formula}: sigma_{component} = {shown} Pa (isosurface"
                     f"{'s, coloured by stress' if several else ', coloured by height'})",
                     font_size=11)
    plotter.show_bounds(xtitle="x [m]", ytitle="y [m]", ztitle="z [m]", font_size=9,
                        fmt="%.3f")
    plotter.camera_position = "iso"
    try:
        with atomic_output(p, overwrite) as tmp:
            plotter.screenshot(str(tmp))
    finally:
        plotter.close()
    return p


def plot_series(table, path, component="zz", overwrite=False):
    """``sigma_<component>`` against time (else timestep, else frame) for every cell of one
    column of the grid, cells (nx // 2, ny // 2, k), one line per layer k (the paper's Section 8
    evolution). The title names the column by its indices, and says "central" only when it is
    (odd nx and ny)."""
    p = _check_out(path, overwrite)
    plt = _figure()
    nx, ny = int(table["ix"].max()) + 1, int(table["iy"].max()) + 1
    nz = int(table["iz"].max()) + 1
    ci, cj = nx // 2, ny // 2
    col = table[(table["ix"] == ci) & (table["iy"] == cj)]
    if col["time"].notna().all():
        xkey, xlabel = "time", "time [s]"
    elif col["step"].notna().all():
        xkey, xlabel = "step", "timestep"
    else:
        xkey, xlabel = "frame", "frame"
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    for iz, sub in col.groupby("iz"):
        ax.plot(sub[xkey].astype(float), sub["s_" + component] / 1e3, marker=".",
                label=f"layer {iz}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"σ_{component} [kPa] (tension positive)")
    where = "the central column" if nx % 2 and ny % 2 else "the column"
    ax.set_title(f"{table.attrs.get('formula', '')} σ_{component} of {where} of cells "
                 f"({ci}, {cj}, k) of the {nx}×{ny}×{nz} grid (layer 0 at the bottom)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    _save_figure(fig, p, overwrite, dpi=130)
    return p
