#!/usr/bin/env python3
"""Writes VTK files with VTK itself (python3-vtk9), for tests/geometry/test_vtk_file.cpp.

Usage: write_vtk_models.py OUT_DIR
       write_vtk_models.py --seeds OUT_DIR   (the small committed fuzz seeds,
                                              tests/data/vtk/seeds: no .ref files)

Surfaces (a sphere of triangles, a cube of quads, the sphere as triangle
strips) in every encoding VTK writes: legacy ASCII and BINARY (format 5.1 with
OFFSETS/CONNECTIVITY and 4.2 with the old cell lists), XML .vtp ascii,
binary (base64) and appended (raw and base64), uncompressed and zlib, little
and big endian, UInt32 and UInt64 headers, Int64 and Int32 connectivity.
Tetrahedral meshes (vtkDelaunay3D of random points) as legacy ASCII/BINARY
and XML .vtu.

Beside each model file NAME.EXT it writes NAME.EXT.ref: what VTK's own
reader reads back from that file:

    points N        then N lines "x y z" (%.17g)
    triangles M     then M lines "a b c"  (vtkTriangleFilter of the surface)
    polys K         then K lines "n i1 .. in"  (the cells as stored)
    strips S        then S lines "n i1 .. in"
    tets T          then T lines "a b c d"  (unstructured grids only)

and, last, OUT_DIR/manifest.txt: one line "KIND NAME.EXT" per file, KIND
being "surface" or "tetmesh".
"""
import os
import random
import sys

import vtk


SMALL = False  # --seeds: coarse models


def sphere():
    s = vtk.vtkSphereSource()
    s.SetCenter(0.25, -0.5, 1.0)
    s.SetRadius(2.0)
    s.SetThetaResolution(6 if SMALL else 24)
    s.SetPhiResolution(4 if SMALL else 16)
    s.Update()
    return s.GetOutput()  # float points, triangles, point normals


def cube():
    c = vtk.vtkCubeSource()
    c.SetBounds(-1.0, 2.0, -0.5, 1.5, 0.25, 1.0)
    c.SetOutputPointsPrecision(vtk.vtkAlgorithm.DOUBLE_PRECISION)
    c.Update()
    # The source gives each face its own 4 points (for normals): merge them,
    # so the cube is one closed surface of 6 quads on 8 points.
    clean = vtk.vtkCleanPolyData()
    clean.SetInputData(c.GetOutput())
    clean.PointMergingOn()
    clean.Update()
    return clean.GetOutput()


def strips():
    st = vtk.vtkStripper()
    st.SetInputData(sphere())
    st.SetMaximumLength(20)
    st.Update()
    out = st.GetOutput()
    assert out.GetNumberOfStrips() > 0
    return out


def tets():
    rng = random.Random(7)
    pts = vtk.vtkPoints()
    pts.SetDataTypeToDouble()
    for _ in range(12 if SMALL else 80):
        pts.InsertNextPoint(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 2))
    poly = vtk.vtkPolyData()
    poly.SetPoints(pts)
    d = vtk.vtkDelaunay3D()
    d.SetInputData(poly)
    d.Update()
    return d.GetOutput()


def cells_of(array):
    out = []
    ids = vtk.vtkIdList()
    array.InitTraversal()
    while array.GetNextCell(ids):
        out.append([ids.GetId(k) for k in range(ids.GetNumberOfIds())])
    return out


def write_ref(path, data):
    with open(path + ".ref", "w") as f:
        pts = data.GetPoints()
        n = pts.GetNumberOfPoints() if pts else 0
        f.write("points %d\n" % n)
        for i in range(n):
            f.write("%.17g %.17g %.17g\n" % pts.GetPoint(i))
        if isinstance(data, vtk.vtkPolyData):
            tri = vtk.vtkTriangleFilter()
            tri.SetInputData(data)
            tri.PassVertsOff()
            tri.PassLinesOff()
            tri.Update()
            t = cells_of(tri.GetOutput().GetPolys())
            f.write("triangles %d\n" % len(t))
            for c in t:
                f.write("%d %d %d\n" % tuple(c))
            for name, array in (("polys", data.GetPolys()), ("strips", data.GetStrips())):
                cs = cells_of(array)
                f.write("%s %d\n" % (name, len(cs)))
                for c in cs:
                    f.write(" ".join(str(v) for v in [len(c)] + c) + "\n")
        else:
            t = []
            for i in range(data.GetNumberOfCells()):
                if data.GetCellType(i) == vtk.VTK_TETRA:
                    ids = data.GetCell(i).GetPointIds()
                    t.append([ids.GetId(k) for k in range(4)])
            f.write("tets %d\n" % len(t))
            for c in t:
                f.write("%d %d %d %d\n" % tuple(c))


def read_back(path):
    ext = os.path.splitext(path)[1]
    if ext == ".vtk":
        r = vtk.vtkGenericDataObjectReader()
    elif ext == ".vtp":
        r = vtk.vtkXMLPolyDataReader()
    else:
        r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    out = r.GetOutput()
    assert out is not None and out.GetNumberOfPoints() > 0, path
    return out


def legacy(data, path, binary, version):
    w = vtk.vtkPolyDataWriter() if isinstance(data, vtk.vtkPolyData) else vtk.vtkUnstructuredGridWriter()
    w.SetInputData(data)
    w.SetFileName(path)
    if binary:
        w.SetFileTypeToBinary()
    else:
        w.SetFileTypeToASCII()
    if version == 42:
        w.SetFileVersion(42)  # the old "POLYGONS n size" cell lists in int
    assert w.Write() == 1, path


def xml(data, path, mode, encode=True, zlib=False, big=False, uint64=False, int32=False):
    w = vtk.vtkXMLPolyDataWriter() if isinstance(data, vtk.vtkPolyData) else vtk.vtkXMLUnstructuredGridWriter()
    w.SetInputData(data)
    w.SetFileName(path)
    {"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary,
     "appended": w.SetDataModeToAppended}[mode]()
    w.SetEncodeAppendedData(encode)
    if zlib:
        w.SetCompressorTypeToZLib()
        w.SetBlockSize(4096)  # several blocks per array
    else:
        w.SetCompressorTypeToNone()
    if big:
        w.SetByteOrderToBigEndian()
    if uint64:
        w.SetHeaderTypeToUInt64()
    if int32:
        w.SetIdTypeToInt32()
    assert w.Write() == 1, path


def main():
    global SMALL
    args = sys.argv[1:]
    SMALL = args[:1] == ["--seeds"]
    out = args[-1]
    os.makedirs(out, exist_ok=True)
    manifest = []
    seed_encodings = ("legacy-ascii-51", "legacy-binary-51", "legacy-binary-42", "ascii",
                      "binary-zlib", "appended-raw", "appended-base64-zlib",
                      "binary-zlib-big-uint64")

    def emit(kind, name, write):
        if SMALL and not any(name.endswith("-" + e + ext) for e in seed_encodings
                             for ext in (".vtk", ".vtp", ".vtu")):
            return
        path = os.path.join(out, name)
        write(path)
        read_back(path)
        if SMALL:
            return
        write_ref(path, read_back(path))
        manifest.append("%s %s" % (kind, name))

    xml_variants = [
        ("ascii", dict(mode="ascii")),
        ("binary", dict(mode="binary")),
        ("binary-zlib", dict(mode="binary", zlib=True)),
        ("appended-raw", dict(mode="appended", encode=False)),
        ("appended-raw-zlib", dict(mode="appended", encode=False, zlib=True)),
        ("appended-base64", dict(mode="appended", encode=True)),
        ("appended-base64-zlib", dict(mode="appended", encode=True, zlib=True)),
        ("binary-zlib-big-uint64", dict(mode="binary", zlib=True, big=True, uint64=True)),
        ("appended-raw-big-int32", dict(mode="appended", encode=False, big=True, int32=True)),
        ("appended-raw-zlib-uint64-int32", dict(mode="appended", encode=False, zlib=True,
                                                uint64=True, int32=True)),
    ]
    for model, data in (("sphere", sphere()), ("cube", cube()), ("strips", strips()),
                        ("tets", tets())):
        kind = "tetmesh" if model == "tets" else "surface"
        xml_ext = "vtu" if model == "tets" else "vtp"
        for enc, binary in (("ascii", False), ("binary", True)):
            for version in (51, 42):
                emit(kind, "%s-legacy-%s-%d.vtk" % (model, enc, version),
                     lambda p, b=binary, v=version: legacy(data, p, b, v))
        for enc, kw in xml_variants:
            emit(kind, "%s-%s.%s" % (model, enc, xml_ext), lambda p, kw=kw: xml(data, p, **kw))
    if not SMALL:
        with open(os.path.join(out, "manifest.txt"), "w") as f:
            f.write("\n".join(manifest) + "\n")


if __name__ == "__main__":
    main()
