"""Write the box container's ASCII STL meshes (floor and four side walls), normals inward,
next to this script (run: python3 make_stl.py)."""
from pathlib import Path

HERE = Path(__file__).resolve().parent
L, H = 0.021, 0.06


def quad(name, a, b, c, d, n):
    # two triangles a-b-c and a-c-d, counter-clockwise seen from the inside (normal n)
    tri = lambda p, q, r: ("  facet normal %g %g %g\n    outer loop\n" % n +
                           "".join("      vertex %.6f %.6f %.6f\n" % v for v in (p, q, r)) +
                           "    endloop\n  endfacet\n")
    with open(HERE / (name + ".stl"), "w") as fh:
        fh.write(f"solid {name}\n" + tri(a, b, c) + tri(a, c, d) + f"endsolid {name}\n")


def main():
    quad("floor", (0, 0, 0), (L, 0, 0), (L, L, 0), (0, L, 0), (0, 0, 1))
    quad("xlo", (0, 0, 0), (0, L, 0), (0, L, H), (0, 0, H), (1, 0, 0))
    quad("xhi", (L, 0, 0), (L, 0, H), (L, L, H), (L, L, 0), (-1, 0, 0))
    quad("ylo", (0, 0, 0), (0, 0, H), (L, 0, H), (L, 0, 0), (0, 1, 0))
    quad("yhi", (0, L, 0), (L, L, 0), (L, L, H), (0, L, H), (0, -1, 0))


if __name__ == "__main__":   # importing (pytest --doctest-modules) writes nothing
    main()
