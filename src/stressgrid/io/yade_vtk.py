"""YADE's own VTK output: ``VTKRecorder`` and ``export.VTKExporter`` files.

``sg.read("spheres.4000.vtu", contacts="intrs.4000.vtp", normal_only=True)`` (VTKRecorder) or
``sg.read("run-spheres-00000004.vtk", contacts="run-intrs-00000004.vtk")`` (VTKExporter); a glob
(``"spheres.*.vtu"``) reads a series, one frame per file pair. Every array a file holds is read
through VTK, so ASCII, binary, appended and zlib-compressed files all work.

What YADE writes (``pkg/dem/VTKRecorder.cpp`` ``VTKRecorder::action``, ``py/export.py``
``VTKExporter``):

- ``VTKRecorder(recorders=['spheres', 'intr', ...])`` writes ``<fileName>spheres.<iter>.vtu``:
  one point per sphere at its centre (wrapped into the cell when periodic), with point arrays
  ``radii`` and, when their recorders are on, ``id``, ``mass``, ``linVelVec``, ``angVelVec``;
  and ``<fileName>intrs.<iter>.vtp``: the points are the centres of **all** bodies (walls too),
  each real interaction a line from id1's point to id2's, with cell arrays ``forceN`` (the signed
  normal force, compression positive) and ``absForceT`` (the absolute values of the shear force's
  three components). The direction of the shear force is lost, there is no contact point, and no
  body id: the reader matches each line's ends to the spheres by position, reads only the normal
  force (``normal_only=True`` says that this is wanted), and rebuilds each contact point from the
  radii. Interactions with walls are skipped by VTKRecorder by default (``skipFacetIntr``); lines
  that end at a body that is not a sphere are dropped (there is no contact point) and counted.
  In a periodic scene, VTKRecorder writes force values for interactions across the cell
  boundary but no lines for them, so its values do not line up with its lines: the reader
  refuses VTKRecorder interactions with ``cell=`` (and a file whose arrays and lines differ in
  number). A periodic scene read without ``cell=`` cannot be told apart; export its
  interactions with VTKExporter. Dropped wall lines leave the frame without its wall contacts, which derived
  kinematics then refuse.
- ``export.VTKExporter(base).exportSpheres(what=...)`` writes ``<base>-spheres-<n>.vtk`` (legacy
  POLYDATA): the sphere centres (wrapped when periodic) with ``radius`` and the ``what`` arrays;
  ``exportInteractions(what=...)`` writes ``<base>-intrs-<n>.vtk``: two points per interaction,
  ``pos(id1)`` and ``pos(id2) + hSize * cellDist`` (the image next to id1, so periodic branches
  are exact), a line between them, and the ``what`` cell arrays. The arrays are what the user
  asked for; the reader takes (names compared without case):

  - normal and shear force vectors, the force on id2 (YADE's ``i.phys``): ``normalForce`` /
    ``fn`` and ``shearForce`` / ``fs``;
  - optionally the contact point ``contactPoint`` / ``cp`` (``i.geom.contactPoint``; else it is
    rebuilt from the radii);
  - spheres: ``radius``, and optionally ``id``, ``mass``, ``vel`` / ``linVel``, ``angVel``.

  The recipe: ``e.exportSpheres(what=dict(id='b.id', mass='b.state.mass', vel='b.state.vel',
  angVel='b.state.angVel'))`` and ``e.exportInteractions(what=dict(
  normalForce='i.phys.normalForce', shearForce='i.phys.shearForce',
  contactPoint='i.geom.contactPoint'))``. VTKExporter prints ``%g`` (6 significant digits).

Conventions are those of :mod:`stressgrid.io.yade`: ``Fn + Fs`` is the force on id2, and a line
end that is not a sphere is a wall body when ``walls=True`` (its contact's force is the force
on the sphere); without it such a line is an error.
Periodic cells: ``cell=O.cell.size``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ReadError
from ._registry import register_reader
from .yade import YadeReader

__all__ = ["YadeVtkReader"]


def sniff_vtk(head: bytes, path) -> bool:
    text = head.lstrip()
    if text.startswith(b"# vtk DataFile"):
        return b"POLYDATA" in head
    return (text.startswith(b"<?xml") or text.startswith(b"<VTKFile")) and \
        b"UnstructuredGrid" in head[:400]


def _mesh(path, what):
    import pyvista as pv

    try:
        return pv.read(str(path))
    except Exception as exc:        # VTK's readers raise many kinds of errors
        raise ReadError(path, f"VTK could not read it ({type(exc).__name__}: {exc})",
                        expected=what) from None


def _array(data, names, ncomp, path, what=None):
    """The first array of ``data`` whose name is one of ``names`` (without case), with
    ``ncomp`` components; None when there is none (a ReadError when ``what`` says it is
    required)."""
    have = {k.lower(): k for k in data.keys()}
    for n in names:
        if n.lower() in have:
            arr = np.asarray(data[have[n.lower()]], dtype=np.float64)
            if arr.ndim == 1 and ncomp == 1 or arr.ndim == 2 and arr.shape[1] == ncomp:
                return arr
            raise ReadError(path, f"array '{have[n.lower()]}' has shape {arr.shape}",
                            expected=f"{ncomp} component{'s' if ncomp > 1 else ''} per entry")
    if what is not None:
        raise ReadError(path, f"has no {what} array (found: {', '.join(data.keys()) or 'none'})",
                        expected=" or ".join(f"'{n}'" for n in names))
    return None


def _body_ids(s1, s2, p1, p2, sid):
    """Body ids of the two ends of every line: the sphere's id, or, for an end at a body that
    is not a sphere, an id above every sphere's, one per position, numbered in order of first
    appearance (the first ends, then the second)."""
    ends = np.concatenate([s1, s2])
    pos = np.concatenate([p1, p2])
    ids = sid[np.maximum(ends, 0)]
    other = np.flatnonzero(ends < 0)
    if other.size:
        _, first, inverse = np.unique(pos[other], axis=0, return_index=True, return_inverse=True)
        rank = np.empty(len(first), np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(first))
        ids[other] = int(sid.max()) + 1 + rank[inverse.ravel()]
    return ids[:len(s1)], ids[len(s1):]


@register_reader("yade-vtk", extensions=(".vtu", ".vtk"), sniff=sniff_vtk,
                 description="YADE VTKRecorder spheres .vtu + contacts=: intrs .vtp "
                             "(normal_only=True), or export.VTKExporter spheres/intrs .vtk")
class YadeVtkReader(YadeReader):
    """YADE ``VTKRecorder`` / ``export.VTKExporter`` files (see the module docstring).

    Options: ``normal_only`` (required for VTKRecorder interactions, which lack the shear
    force's direction), ``density`` (when the spheres file has no ``mass``), ``cell``
    (``O.cell.size`` of a periodic scene), ``gravity`` (default (0, 0, -9.81)), ``walls``
    (as for :mod:`stressgrid.io.yade`; ``True``: bodies at line ends that are not spheres are
    walls).
    """

    def __init__(self, path, contacts=None, walls=None, density=None, cell=None,
                 gravity=(0.0, 0.0, -9.81), normal_only=False, **options):
        super().__init__(path, contacts, walls, density=density, cell=cell, gravity=gravity,
                         **options)
        self.normal_only = bool(normal_only)

    # ------------------------------------------------------------------ particles
    def _particles(self):
        p = self.path
        mesh = _mesh(p, "a YADE spheres file (VTKRecorder .vtu or VTKExporter .vtk)")
        x = np.asarray(mesh.points, dtype=np.float64).reshape(-1, 3)
        if len(x) == 0:
            raise ReadError(p, "holds no spheres", expected="one point per sphere")
        data = mesh.point_data
        radius = _array(data, ("radii", "radius"), 1, p, "sphere radius")
        ids = _array(data, ("id", "ids"), 1, p)
        notes = {"vtk": "VTKRecorder" if p.suffix == ".vtu" else "VTKExporter"}
        if ids is None:
            ids = np.arange(len(x), dtype=np.int64)
            notes["ids"] = "row order of the spheres file (it has no id array)"
        else:
            if np.any(ids != np.round(ids)) or np.any(ids < 0):
                raise ReadError(p, "the id array holds a value that is not a body id",
                                expected="non-negative integers")
            ids = ids.astype(np.int64)
            if len(np.unique(ids)) != len(ids):
                raise ReadError(p, "the id array names a body twice", expected="each sphere "
                                                                              "once")
        table = {"id": ids, "x": x[:, 0], "y": x[:, 1], "z": x[:, 2], "radius": radius}
        for key, names in (("v", ("linVelVec", "vel", "linVel", "velocity")),
                           ("w", ("angVelVec", "angVel", "angularVelocity"))):
            arr = _array(data, names, 3, p)
            if arr is not None:
                for a, c in enumerate("xyz"):
                    table[key + c] = arr[:, a]
        mass = _array(data, ("mass",), 1, p)
        if mass is not None:
            table["mass"] = mass
            notes["mass"] = "from the file"
        elif self.density is not None:
            table["density"] = self._densities({"x": x[:, 0]}, p)
            notes["mass"] = "from density= and the radius"
        else:
            raise ReadError(p, "has no 'mass' array", expected="the 'mass' recorder "
                            "(VTKRecorder) or what=dict(mass='b.state.mass') (VTKExporter), or "
                            "density= (CLI --density)")
        self._spheres = (ids, x, radius)
        return ids, table, notes

    # ------------------------------------------------------------------ interactions
    def _interaction_table(self):
        p = self.contacts_path
        mesh = _mesh(p, "a YADE interactions file (VTKRecorder intrs .vtp or VTKExporter "
                        "intrs .vtk)")
        pts = np.asarray(mesh.points, dtype=np.float64).reshape(-1, 3)
        lines = np.asarray(mesh.lines, dtype=np.int64) if mesh.n_lines else np.zeros(0, np.int64)
        if len(lines) % 3 or np.any(lines[0::3] != 2):
            raise ReadError(p, "has cells that are not two-point lines",
                            expected="one line (2 points) per interaction")
        ends = lines.reshape(-1, 3)[:, 1:]
        n = len(ends)
        cells = mesh.cell_data
        recorder = _array(cells, ("forceN",), 1, p) is not None
        sizes = {k: len(np.asarray(cells[k])) for k in cells.keys()}
        if any(s != n for s in sizes.values()):
            k = next(k for k, s in sizes.items() if s != n)
            raise ReadError(p, f"array '{k}' has {sizes[k]} values for {n} lines",
                            expected="one value per line (VTKRecorder writes extra values for "
                                     "interactions across a periodic cell's boundary and no "
                                     "lines for them: export the interactions of periodic "
                                     "scenes with export.VTKExporter)")
        p1, p2 = pts[ends[:, 0]], pts[ends[:, 1]]
        sid, sx, srad = self._spheres
        s1, s2 = self._match(p1, sx, srad), self._match(p2, sx, srad)
        # bodies that are not spheres (walls) get ids above every sphere's, one per position
        wall_end = (s1 < 0) | (s2 < 0)
        if wall_end.any() and self.wall_map is None:
            k = int(np.flatnonzero(wall_end)[0])
            end = p1[k] if s1[k] < 0 else p2[k]
            raise ReadError(p, f"line {k + 1} (of the file's interaction lines) ends at "
                               f"({end[0]:.6g}, {end[1]:.6g}, {end[2]:.6g}), where no sphere of "
                               f"{self.path.name} is", expected="walls=True (CLI --walls bodies) "
                            "when bodies that are not spheres are walls, or cell=O.cell.size "
                            "(CLI --cell) for a periodic scene, whose interactions end at images")
        id1, id2 = _body_ids(s1, s2, p1, p2, sid)
        both_walls = (s1 < 0) & (s2 < 0)
        nrm = p2 - p1
        dist = np.linalg.norm(nrm, axis=1)
        nrm = nrm / np.where(dist > 0, dist, 1.0)[:, None]
        col = {"id1": id1.astype(float), "id2": id2.astype(float)}
        info = {}
        if recorder:
            if self.cell is not None:
                raise ReadError(p, "is a VTKRecorder interaction file of a periodic scene "
                                   "(cell= given): VTKRecorder writes force values but no lines "
                                   "for interactions across the cell's boundary, so its values "
                                   "do not line up with its lines",
                                expected="the interactions of periodic scenes exported with "
                                         "export.VTKExporter(...).exportInteractions")
            if not self.normal_only:
                raise ReadError(p, "is a VTKRecorder interaction file: its absForceT holds the "
                                   "absolute values of the shear force's components, so the "
                                   "shear force's direction is lost",
                                expected="normal_only=True (CLI --normal-only) for the normal "
                                         "forces only, or export the interactions with "
                                         "export.VTKExporter(...).exportInteractions(what=dict("
                                         "normalForce='i.phys.normalForce', "
                                         "shearForce='i.phys.shearForce', "
                                         "contactPoint='i.geom.contactPoint'))")
            fn = _array(cells, ("forceN",), 1, p)[:, None] * nrm     # on id2, compression > 0
            fs = np.zeros_like(fn)
            info["forces"] = "normal only (VTKRecorder forceN; the shear force is not read)"
        else:
            fn = _array(cells, ("normalForce", "fn"), 3, p, "normal force vector")
            fs = _array(cells, ("shearForce", "fs"), 3, p)
            if fs is None:
                if not self.normal_only:
                    raise ReadError(p, "has a normal force but no shear force array",
                                    expected="'shearForce' (what=dict(shearForce="
                                             "'i.phys.shearForce')), or normal_only=True")
                fs = np.zeros_like(fn)
                info["forces"] = "normal only (no shear force array)"
        for a, c in enumerate("xyz"):
            col["Fn" + c] = fn[:, a]
            col["Fs" + c] = fs[:, a]
        cp = None if recorder else _array(cells, ("contactPoint", "cp"), 3, p)
        pair = ~wall_end
        if cp is None:
            # spheres: YADE's ScGeom point x1 + (r1 - d/2) n, d = r1 + r2 - |x2 - x1|
            r1 = np.where(s1 >= 0, srad[np.maximum(s1, 0)], 0.0)
            r2 = np.where(s2 >= 0, srad[np.maximum(s2, 0)], 0.0)
            pen = r1 + r2 - dist
            col["penetrationDepth"] = np.where(pair, pen, 0.0)
            for a, c in enumerate("xyz"):
                col["n" + c] = nrm[:, a]
            keep = pair
            info["contact_points"] = "rebuilt from the radii (spheres)"
        else:
            for a, c in enumerate("xyz"):
                col["cp" + c] = cp[:, a]
            keep = ~both_walls
        if self.cell is not None:
            # the branch the file gives (p2 - p1) against the wrapped spheres: cellDist
            L = self.cell
            x1 = np.where((s1 >= 0)[:, None], sx[np.maximum(s1, 0)], p1)
            x2 = np.where((s2 >= 0)[:, None], sx[np.maximum(s2, 0)], p2)
            cd = np.round(((p2 - p1) - (x2 - x1)) / L)
            for a, c in enumerate("xyz"):
                col["cd" + c] = cd[:, a]
            if cp is not None:
                # the contact point lies next to the file's (unwrapped) positions: move it with
                # id1, or with id2 when id1 is a wall body
                move = np.where((s1 >= 0)[:, None], x1 - p1, x2 - p2)
                for a, c in enumerate("xyz"):
                    col["cp" + c] = col["cp" + c] + move[:, a]
        dropped = int((~keep).sum())
        if dropped:
            info["wall_lines_dropped"] = dropped
            info["note"] = ("interactions with bodies that are not spheres have no contact "
                            "point in this file and were dropped")
        self._vtk_walls = bool(np.any(wall_end & keep))
        names = list(col)
        col = {k: v[keep] for k, v in col.items()}
        self._vtk_info = info
        self._vtk_missing_walls = bool(dropped)
        return col, names, 1

    def _match(self, pos, sx, srad):
        """Row of the sphere at each position (-1: no sphere there, a wall body), by nearest
        centre within 1e-3 of the smallest radius (distances periodic in the cell, if any)."""
        from scipy.spatial import cKDTree

        if len(pos) == 0:
            return np.zeros(0, np.int64)
        if self.cell is None:
            dist, hit = cKDTree(sx).query(pos)
        else:
            L = self.cell

            def wrap(v):
                w = np.mod(v, L)
                return np.where(w >= L, 0.0, w)

            dist, hit = cKDTree(wrap(sx), boxsize=L).query(wrap(pos))
        return np.where(dist <= 1e-3 * float(srad.min()), hit, -1)

    def _read_frame(self, k):
        self._vtk_missing_walls = False
        self._vtk_info = {}
        return super()._read_frame(k)

    def _frame_notes(self):
        return self._vtk_info, self._vtk_missing_walls

