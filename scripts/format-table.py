#!/usr/bin/env python3
"""The per-format table of issue 14: each obstacle format written by a real
tool's library, loaded and planned by cannula, and every success checked
independently of cannula.

  /usr/bin/python3 scripts/format-table.py BUILD/cannula [OUT_DIR]

Prints a Markdown table; exits 1 when a file that should load does not, or
a success fails the independent check.

The example scene's six spheres (assets/example/example.json, with tube
diameters and a clearance added) are written as
- label volumes by nibabel (.nii, .nii.gz) and VTK (.mha): voxels of 0.1 cm
  whose box meets a sphere (so the voxels hold every sphere);
- triangle meshes by VTK (vtkSphereSource, legacy .vtk ASCII and binary,
  .vtp ascii, binary + zlib and appended raw);
- a tetrahedral mesh by VTK (vtkDelaunay3D of each sphere's points, .vtu);
- point clouds by VTK (vtkPLYWriter, ASCII and binary) and numpy (.xyz):
  points 0.05 cm apart on each sphere, balls of radius 0.1 cm;
and each file replaces the spheres in a copy of the scene, planned with
`cannula batch` over the scene's four targets. Each success is checked
without cannula: the backbone recomputed from the plan's tube values with
CONTRACT section 1's kinematics (as shared/contract/check_plan.py does),
sampled every 0.01 cm, and each sample's distance to what the file holds
measured by another library: VTK's vtkImplicitPolyDataDistance for meshes
and the tetmesh's surface, scipy's k-d tree for the balls, and the exact
distance to the labelled voxel boxes (numpy) for label volumes. Needs
python3-vtk9, python3-nibabel, python3-scipy (Debian).
"""
import json
import math
import os
import subprocess
import sys
import tempfile

import nibabel
import numpy as np
import vtk
from scipy.spatial import cKDTree
from vtk.util import numpy_support

SCRIPT_DIR = os.path.dirname(os.path.abspath(__file__))
EXAMPLE = os.path.join(SCRIPT_DIR, "..", "assets", "example", "example.json")
DIAMETERS = [0.277, 0.221, 0.177]
CLEARANCE = 0.05
VOXEL = 0.1
CLOUD_RADIUS = 0.1


def spheres(scene):
    return [(np.array(o["center"], float), float(o["radius"])) for o in scene["obstacles"]]


# --- writers ------------------------------------------------------------------


def voxel_grid(balls):
    lo = np.min([c - r for c, r in balls], axis=0) - 2 * VOXEL
    hi = np.max([c + r for c, r in balls], axis=0) + 2 * VOXEL
    n = np.ceil((hi - lo) / VOXEL).astype(int)
    idx = np.indices(n).reshape(3, -1).T
    box_lo = lo + idx * VOXEL - 0.5 * VOXEL  # voxel centres at lo + i * VOXEL
    labels = np.zeros(len(idx), np.uint8)
    for label, (c, r) in enumerate(balls, 1):
        nearest = np.clip(c, box_lo, box_lo + VOXEL)
        labels[np.linalg.norm(nearest - c, axis=1) <= r] = label
    return lo, n, labels.reshape(n)


def write_nifti(balls, path):
    lo, n, labels = voxel_grid(balls)
    affine = np.diag([VOXEL * 10, VOXEL * 10, VOXEL * 10, 1.0])  # mm: the file's units
    affine[:3, 3] = lo * 10
    image = nibabel.Nifti1Image(labels, affine)
    image.set_qform(affine, code=1)
    image.set_sform(affine, code=1)
    nibabel.save(image, path)
    # nibabel's affine maps to RAS; ITK reads NIfTI into LPS.
    return {"type": "labelmap", "file": path, "units": "mm", "space": "RAS"}


def write_mha(balls, path):
    lo, n, labels = voxel_grid(balls)
    image = vtk.vtkImageData()
    image.SetDimensions(*[int(v) for v in n])
    image.SetSpacing(VOXEL * 10, VOXEL * 10, VOXEL * 10)
    image.SetOrigin(*(lo * 10))
    array = numpy_support.numpy_to_vtk(labels.transpose(2, 1, 0).ravel(), deep=True,
                                       array_type=vtk.VTK_UNSIGNED_CHAR)
    image.GetPointData().SetScalars(array)
    writer = vtk.vtkMetaImageWriter()
    writer.SetFileName(path)
    writer.SetInputData(image)
    writer.SetCompression(False)
    writer.Write()
    return {"type": "labelmap", "file": path, "units": "mm"}


def sphere_source(c, r, resolution):
    s = vtk.vtkSphereSource()
    s.SetCenter(*c)
    s.SetRadius(r)
    s.SetThetaResolution(resolution)
    s.SetPhiResolution(resolution)
    s.Update()
    return s.GetOutput()


def sphere_surfaces(balls):
    append = vtk.vtkAppendPolyData()
    for c, r in balls:
        append.AddInputData(sphere_source(c, r, 48))
    append.Update()
    return append.GetOutput()


def write_legacy(balls, path, binary):
    writer = vtk.vtkPolyDataWriter()
    writer.SetFileName(path)
    writer.SetInputData(sphere_surfaces(balls))
    writer.SetFileTypeToBinary() if binary else writer.SetFileTypeToASCII()
    writer.Write()
    return {"type": "mesh", "file": path}


def write_vtp(balls, path, mode):
    writer = vtk.vtkXMLPolyDataWriter()
    writer.SetFileName(path)
    writer.SetInputData(sphere_surfaces(balls))
    if mode == "ascii":
        writer.SetDataModeToAscii()
        writer.SetCompressorTypeToNone()
    elif mode == "binary-zlib":
        writer.SetDataModeToBinary()
        writer.SetCompressorTypeToZLib()
    else:
        writer.SetDataModeToAppended()
        writer.EncodeAppendedDataOff()
        writer.SetCompressorTypeToNone()
    writer.Write()
    return {"type": "mesh", "file": path}


def write_vtu(balls, path, jitter):
    """Delaunay3D of each sphere source's points; with jitter each point moved
    radially by up to 1e-3 r (seeded), so no four are coplanar: without it the
    sphere's rings give flat tetrahedra, which cannula refuses."""
    rng = np.random.default_rng(14)
    append = vtk.vtkAppendFilter()
    for c, r in balls:
        xyz = numpy_support.vtk_to_numpy(sphere_source(c, r, 32).GetPoints().GetData()).astype(float)
        if jitter:
            u = xyz - c
            xyz = c + u * (1.0 + 1e-3 * rng.uniform(-1.0, 1.0, (len(u), 1)))
        points = vtk.vtkPoints()
        points.SetData(numpy_support.numpy_to_vtk(xyz, deep=True))
        poly = vtk.vtkPolyData()
        poly.SetPoints(points)
        d = vtk.vtkDelaunay3D()
        d.SetInputData(poly)
        d.Update()
        append.AddInputData(d.GetOutput())
    append.Update()
    writer = vtk.vtkXMLUnstructuredGridWriter()
    writer.SetFileName(path)
    writer.SetInputData(append.GetOutput())
    writer.Write()
    return {"type": "tetmesh", "file": path}


def cloud_points(balls):
    out = []
    for c, r in balls:
        n = int(4 * math.pi * r * r / 0.05**2)
        k = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * k / n)
        theta = math.pi * (1 + 5**0.5) * k
        out.append(c + r * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                                     np.cos(phi)], axis=1))
    return np.concatenate(out)


def write_ply(balls, path, binary):
    points = vtk.vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(cloud_points(balls), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    writer = vtk.vtkPLYWriter()
    writer.SetFileName(path)
    writer.SetInputData(poly)
    writer.SetFileTypeToBinary() if binary else writer.SetFileTypeToASCII()
    writer.Write()
    return {"type": "points", "file": path, "radius": CLOUD_RADIUS}


def write_xyz(balls, path):
    np.savetxt(path, cloud_points(balls), fmt="%.6f", header="x y z")
    return {"type": "points", "file": path, "radius": CLOUD_RADIUS}


# --- independent distances ----------------------------------------------------


def polydata_distance(poly):
    implicit = vtk.vtkImplicitPolyDataDistance()
    implicit.SetInput(poly)
    return lambda p: abs(implicit.EvaluateFunction(*p))  # to the surface; inside checked apart


def read_back_surface(spec):
    if spec["type"] == "tetmesh":
        reader = vtk.vtkXMLUnstructuredGridReader()
        reader.SetFileName(spec["file"])
        surface = vtk.vtkDataSetSurfaceFilter()
        surface.SetInputConnection(reader.GetOutputPort())
        surface.Update()
        return surface.GetOutput()
    reader = vtk.vtkXMLPolyDataReader() if spec["file"].endswith(".vtp") else vtk.vtkPolyDataReader()
    reader.SetFileName(spec["file"])
    reader.Update()
    return reader.GetOutput()


def inside_any(balls, p):
    return any(np.linalg.norm(p - c) < r for c, r in balls)


def checker(spec, balls):
    """min over the samples of the distance to the file's obstacle (negative: inside)."""
    if spec["type"] == "points":
        cloud = cloud_points(balls)
        tree = cKDTree(cloud)
        return lambda pts: float(np.min(tree.query(pts)[0]) - CLOUD_RADIUS)
    if spec["type"] == "labelmap":
        lo, n, labels = voxel_grid(balls)
        centres = lo + np.argwhere(labels > 0) * VOXEL
        tree = cKDTree(centres)

        def f(pts):
            best = math.inf
            for p in pts:
                d0, _ = tree.query(p)
                for i in tree.query_ball_point(p, d0 + VOXEL * math.sqrt(3)):
                    q = np.clip(p, centres[i] - 0.5 * VOXEL, centres[i] + 0.5 * VOXEL)
                    best = min(best, float(np.linalg.norm(p - q)))
            return best
        return f
    surface = polydata_distance(read_back_surface(spec))

    def g(pts):
        best = math.inf
        for p in pts:
            d = surface(p)
            best = min(best, -d if inside_any(balls, p) else d)
        return best
    return g


def backbone(scene, q, step=0.01):
    """Samples of the backbone per tube (CONTRACT section 1), like check_plan.py's tip()."""
    z = np.array(scene["start"]["direction"], float)
    z /= np.linalg.norm(z)
    ref = np.array(scene["start"]["reference"], float)
    x = ref - ref.dot(z) * z
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    p = np.array(scene["start"]["position"], float)
    prev = 0.0
    out = []
    for (l, th), tube in zip(q, scene["robot"]["tubes"]):
        r = tube.get("radius_of_curvature")
        k = 0.0 if not r else 1.0 / r
        c, s = math.cos(th - prev), math.sin(th - prev)
        R = R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        prev = th
        pts = []
        for t in np.linspace(0.0, l, max(2, int(math.ceil(l / step)) + 1)):
            dp = np.array([0, 0, t]) if k == 0 else np.array([(1 - math.cos(k * t)) / k, 0,
                                                               math.sin(k * t) / k])
            pts.append(p + R @ dp)
        out.append(np.array(pts))
        if k == 0:
            dp, Ra = np.array([0, 0, l]), np.eye(3)
        else:
            c, s = math.cos(k * l), math.sin(k * l)
            dp, Ra = np.array([(1 - c) / k, 0, s / k]), np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        p = p + R @ dp
        R = R @ Ra
    return out


def main():
    cannula = os.path.abspath(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp(prefix="cannula-formats-")
    os.makedirs(out, exist_ok=True)
    scene = json.load(open(EXAMPLE))
    for tube, d in zip(scene["robot"]["tubes"], DIAMETERS):
        tube["outer_diameter"] = d
    scene["clearance"] = CLEARANCE
    balls = spheres(scene)
    at = lambda name: os.path.join(out, name)
    formats = [
        ("labelmap .nii", "nibabel 5.0", lambda: write_nifti(balls, at("spheres.nii"))),
        ("labelmap .nii.gz", "nibabel 5.0", lambda: write_nifti(balls, at("spheres.nii.gz"))),
        ("labelmap .mha", "VTK 9.1 vtkMetaImageWriter", lambda: write_mha(balls, at("spheres.mha"))),
        ("mesh .vtk ASCII", "VTK 9.1 vtkPolyDataWriter", lambda: write_legacy(balls, at("ascii.vtk"), False)),
        ("mesh .vtk BINARY", "VTK 9.1 vtkPolyDataWriter", lambda: write_legacy(balls, at("binary.vtk"), True)),
        ("mesh .vtp ascii", "VTK 9.1 vtkXMLPolyDataWriter", lambda: write_vtp(balls, at("ascii.vtp"), "ascii")),
        ("mesh .vtp binary zlib", "VTK 9.1 vtkXMLPolyDataWriter",
         lambda: write_vtp(balls, at("zlib.vtp"), "binary-zlib")),
        ("mesh .vtp appended raw", "VTK 9.1 vtkXMLPolyDataWriter",
         lambda: write_vtp(balls, at("raw.vtp"), "appended")),
        ("tetmesh .vtu (sphere points)", "VTK 9.1 vtkDelaunay3D + vtkXMLUnstructuredGridWriter",
         lambda: write_vtu(balls, at("tets.vtu"), False)),
        ("tetmesh .vtu (jittered points)", "VTK 9.1 vtkDelaunay3D + vtkXMLUnstructuredGridWriter",
         lambda: write_vtu(balls, at("tets-jittered.vtu"), True)),
        ("points .ply ascii", "VTK 9.1 vtkPLYWriter", lambda: write_ply(balls, at("ascii.ply"), False)),
        ("points .ply binary", "VTK 9.1 vtkPLYWriter", lambda: write_ply(balls, at("binary.ply"), True)),
        ("points .xyz", "numpy savetxt", lambda: write_xyz(balls, at("cloud.xyz"))),
    ]
    print("| format | written by | loaded | plans (batch, 4 targets) | independent check of the successes |")
    print("|---|---|---|---|---|")
    failures = 0
    for name, tool, write in formats:
        spec = write()
        spec["name"] = "spheres"
        s = json.loads(json.dumps(scene))
        s["obstacles"] = [spec]
        scene_path = at("".join(ch if ch.isalnum() else "_" for ch in name) + ".json")
        json.dump(s, open(scene_path, "w"), indent=1)
        rows_path = scene_path[:-5] + ".jsonl"
        run = subprocess.run([cannula, "batch", scene_path, "-o", rows_path, "--threads", "2", "-q",
                              "--no-field-cache"], capture_output=True, text=True)
        if run.returncode != 0:
            print("| %s | %s | **no**: %s | - | - |" % (name, tool, run.stderr.strip().splitlines()[-1]))
            # Flat tetrahedra are refused on purpose (exit 2, one line).
            failures += not (name.endswith("(sphere points)") and run.returncode == 2)
            continue
        rows = [json.loads(line) for line in open(rows_path)]
        ok = [r for r in rows if r["status"] == "success"]
        measure = checker(spec, balls)
        worst = math.inf
        bad = 0
        for r in ok:
            q = [(t["length"], t["rotation"]) for t in r["tubes"]]
            pieces = backbone(s, q)
            tip = pieces[-1][-1]
            if np.linalg.norm(tip - np.array(r["target"])) > s["planner"]["tolerance"] + 1e-9:
                bad += 1
                continue
            # Tube i's wall: the samples of the arcs it is the outer wall of.
            margin = math.inf
            for i, pts in enumerate(pieces):
                need = 0.5 * DIAMETERS[i] + CLEARANCE
                margin = min(margin, measure(pts) - need)
            worst = min(worst, margin)
            bad += margin < -1e-6
        failures += bad
        check = ("all %d valid; least margin %.4f cm" % (len(ok), worst) if ok and not bad
                 else "%d of %d fail" % (bad, len(ok)) if ok else "-")
        print("| %s | %s | yes | %d/%d | %s |" % (name, tool, len(ok), len(rows), check))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
