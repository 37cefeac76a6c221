#!/usr/bin/python3
"""Builds cannula planning scenes from real segmented anatomy (Debian packages).

Run with Debian's Python (/usr/bin/python3), which sees python3-nibabel,
python3-skimage, python3-scipy and python3-numpy. `build.sh` beside this file
installs what is missing and runs it; see README.md for what each scene holds.

    /usr/bin/python3 build_scenes.py [--out DIR] [--scenes DIR]

Writes the obstacle files into DIR (default: generated/ beside this script)
and the scene files (*.json, small, committed) into the scenes folder
(default: this script's folder). Deterministic: the same packages give the
same files (targets are drawn by a seeded generator).

Geometry comes from library tools only: skimage.measure.marching_cubes for
surfaces, tetgen for the tetrahedral mesh, octomap-tools' binvox2bt for the
octree; this script only converts between array and file formats.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile

import numpy as np

try:
    import nibabel as nib
    from scipy import ndimage
    from skimage import measure, morphology
except ImportError as e:  # pragma: no cover - depends on the machine
    sys.exit("build_scenes.py: %s (run assets/anatomy/build.sh, or use /usr/bin/python3 "
             "with python3-nibabel python3-skimage python3-scipy installed)" % e)

MRICRON = "/usr/share/mricron/templates"
CRANIUM = "/usr/share/doc/invesalius-examples/examples/Cranium.inv3"
SEED = 20090  # target sampling; changing it changes the committed scenes

# Three tubes in mm, outermost first: straight outer cannula, two pre-curved
# nitinol tubes (radii of the order of published neurosurgical designs).
TUBES = [
    {"name": "outer", "max_length": 75.0, "outer_diameter": 2.0},
    {"name": "middle", "radius_of_curvature": 80.0, "max_length": 40.0, "outer_diameter": 1.5},
    {"name": "inner", "radius_of_curvature": 30.0, "max_length": 30.0, "outer_diameter": 1.0},
]
CLEARANCE = 0.5  # mm, beyond each tube's radius
PLANNER = {"tolerance": 1.0, "spacing": 2.0, "restarts": 10, "seed": 1}

# Free-entry variants (CONTRACT section 7): disc radii (mm) and direction
# cones (degrees) of the entry regions.
BRAIN_DISC_MM, BRAIN_CONE_DEG = 10.0, 20.0
SKULL_DISC_MM, SKULL_CONE_DEG = 4.0, 15.0
NASAL_CONE_DEG = 15.0  # the transnasal scene's cone (its disc is sized from the CT)


def log(msg):
    print("anatomy: " + msg, flush=True)


def need(path):
    if not os.path.exists(path):
        sys.exit("build_scenes.py: %s is missing (install mricron-data and invesalius-examples: "
                 "assets/anatomy/build.sh does it)" % path)
    return path


# ---------------------------------------------------------------- geometry io

def orient_outward(verts, faces):
    """Flips the winding if the enclosed signed volume is negative (a flipped affine)."""
    v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0
    if volume < 0:
        faces = faces[:, ::-1].copy()
        volume = -volume
    return faces, volume


def surface(field, level, affine, pad_value):
    """Marching cubes of `field` at `level`, vertices mapped to world by the 4x4
    voxel-index-to-world `affine`; the field is padded so every surface closes."""
    # Grid values within 0.02 of the level are pushed 0.02 away from it (the
    # surface moves by at most 0.02 voxel): no vertex then lands next to a grid
    # node, so there are no near-zero-area corner triangles, which mesh readers
    # drop (assimp's FindDegenerates: area < 1e-6), opening the surface.
    eps = 0.02 * (level if level > 0 else 1.0)
    field = np.where(np.abs(field - level) < eps,
                     np.where(field >= level, level + eps, level - eps), field)
    padded = np.pad(field, 2, mode="constant", constant_values=pad_value)
    verts, faces, _, _ = measure.marching_cubes(padded, level=level, allow_degenerate=False,
                                                method="lewiner")
    verts = verts - 2.0
    world = verts @ affine[:3, :3].T + affine[:3, 3]
    faces, volume = orient_outward(world, faces.astype(np.int64))
    return world, faces, volume


def write_stl(path, verts, faces):
    """Binary STL, float32, facet normals from the winding (outward)."""
    tri = verts[faces].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = n
    rec["v"] = tri
    with open(path, "wb") as f:
        f.write(b"cannula anatomy: binary STL, mm".ljust(80, b" "))
        f.write(np.uint32(len(faces)).tobytes())
        f.write(rec.tobytes())


def write_off(path, verts, faces):
    with open(path, "w") as f:
        f.write("OFF\n%d %d 0\n" % (len(verts), len(faces)))
        for v in verts:
            f.write("%.6f %.6f %.6f\n" % tuple(v))
        for t in faces:
            f.write("3 %d %d %d\n" % tuple(t))


def tetrahedralize(verts, faces, out_base):
    """tetgen -pq1.4Y on the closed surface (quality bound 1.4, no Steiner points
    on the boundary, so the volume's boundary is the marching-cubes surface);
    writes OUT_BASE.node / OUT_BASE.ele."""
    with tempfile.TemporaryDirectory() as tmp:
        off = os.path.join(tmp, "surface.off")
        write_off(off, verts, faces)
        # relative path: tetgen writes its command line into the files
        subprocess.run(["tetgen", "-pq1.4YQ", "surface.off"], cwd=tmp, check=True,
                       stdout=subprocess.DEVNULL)
        for ext in ("node", "ele"):
            os.replace(os.path.join(tmp, "surface.1." + ext), out_base + "." + ext)
    with open(out_base + ".node") as f:
        nodes = int(f.readline().split()[0])
    with open(out_base + ".ele") as f:
        tets = int(f.readline().split()[0])
    return nodes, tets


def write_binvox(path, occ, origin, res):
    """occ[x, y, z] (bool) on cells [origin + i*res, origin + (i+1)*res).

    binvox2bt maps the run-length index j to x = j / (W*H), z = (j / W) % H,
    y = j % W, and the voxel to the point (x, y, z) * res + translate, which
    falls in the octree cell whose lower corner it is when origin is a
    multiple of res. res = scale / max(dim)."""
    nx, ny, nz = occ.shape
    data = np.ascontiguousarray(occ.transpose(0, 2, 1)).ravel().astype(np.uint8)
    # run-length encoding: (value, count <= 255) byte pairs
    change = np.flatnonzero(np.diff(data)) + 1
    starts = np.concatenate(([0], change))
    lengths = np.diff(np.concatenate((starts, [len(data)])))
    out = bytearray()
    for s, n in zip(starts, lengths):
        value = data[s]
        while n > 0:
            c = min(n, 255)
            out += bytes((value, c))
            n -= c
    scale = res * max(nx, ny, nz)
    with open(path, "wb") as f:
        f.write(("#binvox 1\ndim %d %d %d\ntranslate %.9g %.9g %.9g\nscale %.9g\ndata\n"
                 % (nx, nz, ny, origin[0], origin[1], origin[2], scale)).encode())
        f.write(bytes(out))


def octomap_from_field(field, inv_affine, level, lo, hi, res, out_bt):
    """Octree (.bt) of the cells whose centre has field >= level (trilinear)."""
    k0 = np.floor(np.asarray(lo) / res).astype(int)
    k1 = np.ceil(np.asarray(hi) / res).astype(int)
    axes = [(np.arange(a, b) + 0.5) * res for a, b in zip(k0, k1)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = inv_affine[:3, :3] @ pts + inv_affine[:3, 3:4]
    vals = ndimage.map_coordinates(field, idx, order=1, mode="constant", cval=0.0)
    occ = (vals >= level).reshape(X.shape)
    with tempfile.TemporaryDirectory() as tmp:
        bv = os.path.join(tmp, "cells.binvox")
        write_binvox(bv, occ, k0 * res, res)
        r = subprocess.run(["binvox2bt", "-o", out_bt, bv], check=True, capture_output=True, text=True)
    read = [l for l in r.stdout.splitlines() if "read " in l and "voxels" in l]
    n = int(read[-1].split()[1]) if read else -1
    if n != int(occ.sum()):
        sys.exit("build_scenes.py: binvox2bt read %d voxels, expected %d" % (n, occ.sum()))
    return int(occ.sum())


def largest_component(mask):
    lab, n = ndimage.label(mask)
    if n <= 1:
        return mask
    sizes = ndimage.sum(mask, lab, index=np.arange(1, n + 1))
    return lab == (1 + int(np.argmax(sizes)))


def smooth(mask, sigma):
    return ndimage.gaussian_filter(mask.astype(np.float32), sigma)


def probe_points(rng, mask, affine, spacing, count=20, depth=2.0, band=(2.0, 5.0), outside_in=None):
    """Seeded voxel centres well inside `mask` (>= depth mm from its boundary)
    and just outside it (band mm from it), for the tests that check that the
    obstacle files say the same inside/outside as the masks they came from.
    `outside_in` restricts the outside points (to keep them out of voids that
    a loader may count as solid)."""
    inner = ndimage.distance_transform_edt(mask, sampling=spacing)
    outer = ndimage.distance_transform_edt(~mask, sampling=spacing)
    result = {}
    near = (outer >= band[0]) & (outer <= band[1])
    if outside_in is not None:
        near &= outside_in
    for key, sel in (("inside", inner >= depth), ("outside", near)):
        ijk = np.argwhere(sel)
        pick = np.sort(rng.choice(len(ijk), size=min(count, len(ijk)), replace=False))
        result[key] = [[round(float(c), 3) for c in p] for p in vox_to_world(affine, ijk[pick].astype(float))]
    return result


def sample_targets(rng, groups, count):
    """groups: list of (name, N x 3 candidate points); `count` of each, sorted."""
    targets, names = [], []
    for name, pts in groups:
        if len(pts) < count:
            sys.exit("build_scenes.py: only %d candidate targets in %s" % (len(pts), name))
        pick = np.sort(rng.choice(len(pts), size=count, replace=False))
        for p in pts[pick]:
            targets.append([round(float(c), 3) for c in p])
            names.append(name)
    return targets, names


def scene_json(name, start, obstacles, targets):
    return {
        "name": name,
        "units": "mm",
        "robot": {"tubes": TUBES},
        "start": start,
        "clearance": CLEARANCE,
        "obstacles": obstacles,
        "target": targets[0],
        "targets": targets,
        "planner": PLANNER,
    }


def start_pose(position, direction):
    """A scene's `start`: the entry point (mm, 3 decimals) and direction (6),
    world x as the reference."""
    return {"position": [round(float(c), 3) for c in position],
            "direction": [round(float(c), 6) for c in direction],
            "reference": [1.0, 0.0, 0.0]}


def free_entry_variant(scene, region, cone_deg):
    """A copy of `scene` whose entry the planner may choose (CONTRACT section
    7): `region` for the entry point, `cone_deg` for the direction; the
    nominal pose stays the fixed scene's, inside the region."""
    free = json.loads(json.dumps(scene))
    free["name"] = scene["name"] + "-free-entry"
    free["start"]["region"] = region
    free["start"]["direction_cone"] = cone_deg
    return free


def disc_region(center, normal, radius):
    return {"type": "disc", "center": [round(float(c), 3) for c in center],
            "normal": [round(float(c), 6) for c in normal], "radius": radius}


def write_json(path, obj):
    """Indented JSON with every array of numbers on one line; atomic."""
    text = json.dumps(obj, indent=2)
    text = re.sub(r"\[\s*([-+0-9.eE,\s]+?)\s*\]",
                  lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
    tmp = path + ".tmp-build"
    with open(tmp, "w") as f:
        f.write(text + "\n")
    os.replace(tmp, path)


def rel(path, base):
    return os.path.relpath(path, base).replace(os.sep, "/")


def vox_to_world(affine, ijk):
    return ijk @ affine[:3, :3].T + affine[:3, 3]


# ------------------------------------------------------------ brain (MNI mm)

def itk_to_nibabel(img):
    """The affine map from where ITK puts a NIfTI file's voxels (its qform,
    when the qform code is set) to where nibabel puts them (its sform, when
    set), in RAS; None when they agree."""
    h = img.header
    if int(h["qform_code"]) > 0 and int(h["sform_code"]) > 0:
        X = img.get_sform() @ np.linalg.inv(img.get_qform())
        if not np.allclose(X, np.eye(4)):
            return X
    return None


def brain_obstacle_masks(aal, jhu):
    """The three obstacle structures as voxel masks: lateral ventricles (JHU
    171-175 left, 176-180 right), right pallidum (AAL 76, largest connected
    part), hippocampi (AAL 37, 38), enclosed voids filled."""
    masks = ((jhu >= 171) & (jhu <= 180), largest_component(aal == 76), (aal == 37) | (aal == 38))
    # enclosed voids filled (a mesh obstacle takes every closed shell as a solid)
    return tuple(ndimage.binary_fill_holes(m) for m in masks)


def build_brain(out, scenes_dir, summary):
    aal_img = nib.load(need(os.path.join(MRICRON, "aal.nii.gz")))
    jhu_img = nib.load(need(os.path.join(MRICRON, "jhu189.nii.gz")))
    bet_img = nib.load(need(os.path.join(MRICRON, "ch2bet.nii.gz")))
    aal = np.asanyarray(aal_img.dataobj).astype(np.int32)
    jhu = np.asanyarray(jhu_img.dataobj).astype(np.int32)
    bet = np.asanyarray(bet_img.dataobj)
    A, J = aal_img.affine, jhu_img.affine
    if not np.allclose(A, bet_img.affine):
        sys.exit("build_scenes.py: aal and ch2bet grids differ")
    sigma = 0.7  # voxels (1 mm): takes the staircase off the label masks

    # Lateral ventricles: JHU 171-175 (left), 176-180 (right) -> triangle mesh.
    vent, pall, hip = brain_obstacle_masks(aal, jhu)
    vent_field = smooth(vent, sigma)
    v, f, vol = surface(vent_field, 0.5, J, 0.0)
    vent_path = os.path.join(out, "ventricles.stl")
    write_stl(vent_path, v, f)
    probe_rng = np.random.default_rng(SEED + 2)
    summary["ventricles.stl"] = {"triangles": int(len(f)), "volume_mm3": round(vol, 1),
                                 "voxels": int(vent.sum()),
                                 "probes": probe_points(probe_rng, vent, J, (1.0, 1.0, 1.0))}
    log("ventricles: %d triangles, %.0f mm^3 (%d voxels)" % (len(f), vol, vent.sum()))

    # Right pallidum (AAL 76): closed surface -> tetgen tetrahedral mesh.
    v, f, vol = surface(smooth(pall, sigma), 0.5, A, 0.0)
    base = os.path.join(out, "pallidum_r")
    nodes, tets = tetrahedralize(v, f, base)
    summary["pallidum_r.ele"] = {"nodes": nodes, "tetrahedra": tets, "surface_triangles": int(len(f)),
                                 "volume_mm3": round(vol, 1), "voxels": int(pall.sum()),
                                 "probes": probe_points(probe_rng, pall, A, (1.0, 1.0, 1.0))}
    log("right pallidum: %d nodes, %d tetrahedra (surface %d triangles, %.0f mm^3)"
        % (nodes, tets, len(f), vol))

    # Hippocampi (AAL 37, 38): octree of 0.5 mm cells.
    hip_field = smooth(hip, sigma)
    ijk = np.argwhere(hip)
    lo = vox_to_world(A, ijk.min(0)) - 3.0
    hi = vox_to_world(A, ijk.max(0)) + 3.0
    hip_path = os.path.join(out, "hippocampi.bt")
    cells = octomap_from_field(hip_field, np.linalg.inv(A), 0.5, lo, hi, 0.5, hip_path)
    summary["hippocampi.bt"] = {"resolution_mm": 0.5, "occupied_cells": cells, "voxels": int(hip.sum()),
                                 "probes": probe_points(probe_rng, hip, A, (1.0, 1.0, 1.0))}
    log("hippocampi: %d occupied 0.5 mm cells (%d voxels)" % (cells, hip.sum()))

    # Obstacle masks on the AAL grid, for rejecting targets near obstacles.
    grid = np.indices(aal.shape).reshape(3, -1).T
    world = vox_to_world(A, grid)
    jidx = np.rint(world @ np.linalg.inv(J)[:3, :3].T + np.linalg.inv(J)[:3, 3]).astype(int)
    inside = np.all((jidx >= 0) & (jidx < np.array(jhu.shape)), axis=1)
    vent_on_aal = np.zeros(len(grid), bool)
    vent_on_aal[inside] = vent[tuple(jidx[inside].T)]
    vent_on_aal = vent_on_aal.reshape(aal.shape)
    obstacle_mask = vent_on_aal | pall | hip
    dist_to_obstacle = ndimage.distance_transform_edt(~obstacle_mask)  # mm (1 mm voxels)

    # Entry: right frontal burr hole near Kocher's point (about 3 cm right of
    # the midline, 1 cm anterior to the coronal suture): the top of the brain
    # (ch2bet) above MNI (x, y) = (+30, +12).
    brain = bet > 0
    ex, ey = 30.0, 12.0
    i, j, _ = np.rint(np.linalg.inv(A)[:3, :3] @ [ex, ey, 0.0] + np.linalg.inv(A)[:3, 3]).astype(int)
    column = np.flatnonzero(brain[i, j, :])
    start = vox_to_world(A, np.array([i, j, column.max()], float))

    structures = [("caudate_r (AAL 72)", 72), ("putamen_r (AAL 74)", 74), ("thalamus_r (AAL 78)", 78)]
    reach = sum(t["max_length"] for t in TUBES) - 10.0
    groups = []
    all_pts = []
    for name, label in structures:
        m = ndimage.binary_erosion(aal == label) & (dist_to_obstacle >= 3.0)
        pts = vox_to_world(A, np.argwhere(m).astype(float))
        pts = pts[np.linalg.norm(pts - start, axis=1) <= reach]
        groups.append((name, pts))
        all_pts.append(pts)
    centroid = np.concatenate(all_pts).mean(0)
    direction = (centroid - start) / np.linalg.norm(centroid - start)
    rng = np.random.default_rng(SEED)
    targets, names = sample_targets(rng, groups, 5)
    summary["brain-deep-targets"] = {"start": start.round(3).tolist(),
                                     "direction": direction.round(6).tolist(),
                                     "targets": [{"structure": n, "target": t} for n, t in zip(names, targets)]}
    log("brain: start %s, direction %s, %d targets" % (start.round(1), direction.round(3), len(targets)))

    obstacles = [
        {"type": "mesh", "file": rel(vent_path, scenes_dir), "name": "lateral ventricles"},
        {"type": "tetmesh", "file": rel(base + ".ele", scenes_dir), "name": "right pallidum"},
        {"type": "octomap", "file": rel(hip_path, scenes_dir), "name": "hippocampi"},
    ]
    startj = start_pose(start, direction)
    brain_scene = scene_json("brain-deep-targets", startj, obstacles, targets)
    write_json(os.path.join(scenes_dir, "brain-deep-targets.json"), brain_scene)

    # Free entry: a burr-hole region around the same Kocher's-point entry, a
    # disc of radius BRAIN_DISC_MM in the plane normal to the nominal
    # direction (the burr hole a surgeon may place anywhere over the right
    # frontal area), insertion within BRAIN_CONE_DEG of the nominal direction.
    region = disc_region(start, direction, BRAIN_DISC_MM)
    write_json(os.path.join(scenes_dir, "brain-deep-targets-free-entry.json"),
               free_entry_variant(brain_scene, region, BRAIN_CONE_DEG))
    summary["brain-deep-targets-free-entry"] = {"region": region, "direction_cone": BRAIN_CONE_DEG}

    # The same structures as labelmaps: the atlases' labels read by cannula
    # itself (through ITK) from the package's files, each voxel a 1 mm box in
    # MNI space (RAS), unsmoothed; same entry and targets.
    # ITK places a NIfTI file by its qform when the qform code is set, nibabel
    # (and so this script's masks) by its sform: jhu189's qform (code 2) is
    # the identity, its sform flips x and shifts, so that obstacle carries
    # the transform from ITK's placement to nibabel's (sform * qform^-1).
    jhu_path, aal_path = os.path.join(MRICRON, "jhu189.nii.gz"), os.path.join(MRICRON, "aal.nii.gz")
    ventricles = {"type": "labelmap", "file": jhu_path, "labels": list(range(171, 181)),
                  "space": "RAS", "name": "lateral ventricles"}
    fix = itk_to_nibabel(jhu_img)
    if fix is not None:
        ventricles["transform"] = [[round(float(x), 6) for x in row] for row in fix]
    if itk_to_nibabel(aal_img) is not None:
        sys.exit("build_scenes.py: aal's qform and sform disagree")
    labelmaps = [
        ventricles,
        {"type": "labelmap", "file": aal_path, "labels": [76], "space": "RAS",
         "name": "right pallidum"},
        {"type": "labelmap", "file": aal_path, "labels": [37, 38], "space": "RAS",
         "name": "hippocampi"},
    ]
    write_json(os.path.join(scenes_dir, "brain-deep-targets-labelmap.json"),
               scene_json("brain-deep-targets-labelmap", startj, labelmaps, targets))


# ------------------------------------------- ventricles as a lumen (MNI mm)

# Thinner tubes for planning inside the ventricles (neuroendoscopy-like).
LUMEN_TUBES = [
    {"name": "outer", "max_length": 40.0, "outer_diameter": 1.2},
    {"name": "middle", "radius_of_curvature": 60.0, "max_length": 40.0, "outer_diameter": 0.9},
    {"name": "inner", "radius_of_curvature": 25.0, "max_length": 30.0, "outer_diameter": 0.6},
]


def build_lumen(out, scenes_dir, summary):
    """The lateral ventricles' mesh (written by build_brain) as a lumen
    (`free_inside`): the cannula starts deep in the right frontal horn and
    must stay inside the ventricles to targets deep in the right frontal
    horn and body (JHU 176, 177)."""
    jhu_img = nib.load(need(os.path.join(MRICRON, "jhu189.nii.gz")))
    jhu = np.asanyarray(jhu_img.dataobj).astype(np.int32)
    J = jhu_img.affine
    vent = ndimage.binary_fill_holes((jhu >= 171) & (jhu <= 180))  # as brain_obstacle_masks
    depth = ndimage.distance_transform_edt(vent)  # mm (1 mm voxels)
    horn = vox_to_world(J, np.argwhere((jhu == 176) & (depth >= 3.5)).astype(float))
    entry = horn[np.argmax(horn[:, 1])]  # the most anterior deep point of the frontal horn
    body = vox_to_world(J, np.argwhere((jhu == 177) & (depth >= 3.0)).astype(float))
    direction = body.mean(0) - entry
    direction /= np.linalg.norm(direction)
    cand = vox_to_world(J, np.argwhere(((jhu == 176) | (jhu == 177)) & (depth >= 2.5)).astype(float))
    ahead = (cand - entry) @ direction
    cand = cand[(ahead > 5.0) & (np.linalg.norm(cand - entry, axis=1) < 60.0)]
    rng = np.random.default_rng(SEED + 3)
    targets, _ = sample_targets(rng, [("right lateral ventricle", cand)], 12)
    summary["ventricles-lumen"] = {"start": entry.round(3).tolist(), "direction": direction.round(6).tolist(),
                                   "targets": targets}
    log("ventricles lumen: start %s, direction %s, %d targets"
        % (entry.round(1), direction.round(3), len(targets)))
    scene = scene_json("ventricles-lumen",
                       start_pose(entry, direction),
                       [{"type": "mesh", "file": rel(os.path.join(out, "ventricles.stl"), scenes_dir),
                         "name": "lateral ventricles", "free_inside": True}],
                       targets)
    scene["robot"] = {"tubes": LUMEN_TUBES}
    scene["clearance"] = 0.3
    scene["planner"] = dict(PLANNER, spacing=1.0)
    write_json(os.path.join(scenes_dir, "ventricles-lumen.json"), scene)


# ------------------------------------------------------------- skull CT (mm)

def load_cranium():
    import plistlib
    with tarfile.open(need(CRANIUM), "r:gz") as tar:
        members = {os.path.basename(m.name): m for m in tar.getmembers() if m.isfile()}
        main = plistlib.loads(tar.extractfile(members["main.plist"]).read())
        mat = main["matrix"]
        raw = tar.extractfile(members[mat["filename"]]).read()
    shape = tuple(mat["shape"])  # (slices, rows, columns)
    vol = np.frombuffer(raw, dtype="<" + np.dtype(mat["dtype"]).str[1:]).reshape(shape)
    sx, sy, sz = main["spacing"]
    # InVesalius' surface frame (that of the bundled .vtp surfaces):
    # x = column * sx, y = -row * sy, z = slice * sz (mm).
    affine = np.array([[0, 0, sx, 0], [0, -sy, 0, 0], [sz, 0, 0, 0], [0, 0, 0, 1]], float)
    return vol, affine, main


def skull_bone(vol):
    """The largest connected part of CT >= 226 HU (InVesalius' bone threshold,
    mask_0): drops the head rest and noise."""
    return largest_component(vol >= 226)


def burr_hole(shape, X, start, direction):
    """A 14 mm burr hole: voxels within 7 mm of the entry axis, from 20 mm
    outside to 35 mm inside the entry point."""
    idx = np.indices(shape).reshape(3, -1).T
    rel_p = vox_to_world(X, idx.astype(float)) - start
    t = rel_p @ direction
    radial = np.linalg.norm(rel_p - np.outer(t, direction), axis=1)
    return ((t > -20.0) & (t < 35.0) & (radial <= 7.0)).reshape(shape)


def build_skull(out, scenes_dir, summary):
    vol, X, main = load_cranium()
    sx, sy, sz = main["spacing"]
    log("CT %s: %s voxels, spacing %s mm" % (main.get("name"), vol.shape, main["spacing"]))
    bone = skull_bone(vol)
    skin = vol >= -142                    # InVesalius' skin mask threshold (mask_1)

    # Intracranial space: soft tissue inside the convex hull of the bone in its
    # axial slice (the skull ring has gaps below the threshold, so hole filling
    # leaks), the largest connected part of it.
    enclosed = np.zeros_like(bone)
    for k in range(vol.shape[0]):
        if bone[k].any():
            enclosed[k] = morphology.convex_hull_image(bone[k])
    cavity = largest_component(enclosed & ~bone & (vol > -100) & (vol < 200))
    spacing = (sz, sy, sx)  # array axes (slice, row, column)
    depth = ndimage.distance_transform_edt(~bone, sampling=spacing)
    cpts = vox_to_world(X, np.argwhere(cavity).astype(float))
    log("intracranial space: %d voxels, %.0f cm^3" % (len(cpts), len(cpts) * sx * sy * sz / 1000))

    # Entry: near Kocher's point: 30 mm to the side of the midline, 40 % of the
    # cavity's length behind its front, on the skin. The side of larger x:
    # the other one has a large anterolateral gap in the bone mask.
    mid_x = 0.5 * (cpts[:, 0].min() + cpts[:, 0].max())
    front_y, back_y = cpts[:, 1].min(), cpts[:, 1].max()  # y grows posteriorly
    ex, ey = mid_x + 30.0, front_y + 0.40 * (back_y - front_y)
    col, row = int(round(ex / sx)), int(round(-ey / sy))
    skin_top = np.flatnonzero(skin[:, row, col]).max()
    start = vox_to_world(X, np.array([skin_top, row, col], float))
    centroid = cpts.mean(0)
    direction = (centroid - start) / np.linalg.norm(centroid - start)

    hole = burr_hole(vol.shape, X, start, direction)
    # Voids enclosed in bone are filled: cannula's mesh obstacle takes every
    # closed shell as a solid, so a void's shell would read as bone-free.
    drilled = ndimage.binary_fill_holes(bone & ~hole)
    log("voids in bone filled: %d voxels" % (drilled & ~(bone & ~hole)).sum())
    log("burr hole: %d bone voxels removed" % (bone & hole).sum())
    v, f, volume = surface(smooth(drilled, 0.5), 0.5, X, 0.0)
    skull_path = os.path.join(out, "skull.stl")
    write_stl(skull_path, v, f)
    summary["skull.stl"] = {"triangles": int(len(f)), "volume_mm3": round(volume, 1),
                            "bone_voxels": int(drilled.sum()),
                            "probes": probe_points(np.random.default_rng(SEED + 3), drilled, X, spacing,
                                                   depth=1.5, outside_in=cavity),
                            "burr_hole_axis": [[round(float(c), 3) for c in start + t_ * direction]
                                               for t_ in (0.0, 5.0, 10.0, 15.0)]}
    log("skull: %d triangles, %.0f cm^3 of bone" % (len(f), volume / 1000))

    # Targets: intracranial points >= 15 mm from bone, 40-100 mm deep along
    # the entry axis and within 12 mm of it: inside the robot's reach (the
    # inner tube alone bends 14 mm off its axis over its 30 mm).
    m = cavity & (depth >= 15.0)
    pts = vox_to_world(X, np.argwhere(m).astype(float))
    d = pts - start
    along = d @ direction
    off_axis = np.linalg.norm(d - np.outer(along, direction), axis=1)
    ok = (along >= 40.0) & (along <= 100.0) & (off_axis <= 12.0)
    rng = np.random.default_rng(SEED + 1)
    targets, _ = sample_targets(rng, [("intracranial", pts[ok])], 12)
    summary["skull-ct"] = {"start": start.round(3).tolist(), "direction": direction.round(6).tolist(),
                           "targets": targets}
    log("skull-ct: start %s, direction %s, %d targets" % (start.round(1), direction.round(3), len(targets)))

    obstacles = [{"type": "mesh", "file": rel(skull_path, scenes_dir), "name": "skull"}]
    startj = start_pose(start, direction)
    skull_scene = scene_json("skull-ct", startj, obstacles, targets)
    write_json(os.path.join(scenes_dir, "skull-ct.json"), skull_scene)

    # Free entry: a disc over the burr hole (not a patch of the skull's outer
    # surface: the skull is the obstacle, and an entry on bone is inside its
    # clearance; the tube can only pass through the hole). Centre the nominal
    # entry on the skin, normal the hole's axis, radius SKULL_DISC_MM (the
    # hole's radius is 7 mm, the outer tube's 1 mm plus 0.5 mm clearance),
    # insertion within SKULL_CONE_DEG of the axis.
    region = disc_region(start, direction, SKULL_DISC_MM)
    write_json(os.path.join(scenes_dir, "skull-ct-free-entry.json"),
               free_entry_variant(skull_scene, region, SKULL_CONE_DEG))
    summary["skull-ct-free-entry"] = {"region": region, "direction_cone": SKULL_CONE_DEG}

    build_transnasal(out, scenes_dir, summary, vol, X, skin, mid_x)


# ------------------------------------------- transnasal, same CT (mm)

# Thin tubes for a transnasal approach (endonasal instruments are 1-3 mm
# across): a straight outer cannula from the nostril along the nasal cavity,
# two pre-curved tubes for the last few centimetres.
NASAL_TUBES = [
    {"name": "outer", "max_length": 80.0, "outer_diameter": 1.6},
    {"name": "middle", "radius_of_curvature": 50.0, "max_length": 30.0, "outer_diameter": 1.2},
    {"name": "inner", "radius_of_curvature": 20.0, "max_length": 25.0, "outer_diameter": 0.8},
]
NASAL_CLEARANCE = 0.3  # mm beyond each tube's radius, as the lumen scene
AIR_HU = -400          # air below: halfway between air (-1000) and fat (about -100)


def segment_clearance(dist, inv_affine, a, points, step=0.5):
    """For each of `points`, the smallest value of the distance map `dist`
    (trilinear) along the segment from `a` to it, sampled every `step` mm."""
    out = np.empty(len(points))
    for n, p in enumerate(points):
        k = max(2, int(np.ceil(np.linalg.norm(p - a) / step)) + 1)
        seg = a + np.outer(np.linspace(0.0, 1.0, k), p - a)
        idx = inv_affine[:3, :3] @ seg.T + inv_affine[:3, 3:4]
        out[n] = ndimage.map_coordinates(dist, idx, order=1, mode="nearest").min()
    return out


def build_transnasal(out, scenes_dir, summary, vol, X, skin, mid_x):
    """A transnasal scene on the skull CT: entry disc in a nostril, targets
    in the posterior nasal cavity / sphenoid sinus seen in a straight line
    from it, the bone of the nose and skull base as the obstacle."""
    sx, sy, sz = X[0, 2], -X[1, 1], X[2, 0]
    spacing = (sz, sy, sx)
    Xi = np.linalg.inv(X)
    air = vol < AIR_HU
    # The head: the skin mask closed by a 4-voxel ball (bridges the nostrils'
    # openings), holes filled per axial slice; air inside it is the airway
    # and sinuses, the rest is the air around the head.
    head = ndimage.binary_closing(skin, structure=morphology.ball(4)) | skin
    for k in range(vol.shape[0]):
        head[k] = ndimage.binary_fill_holes(head[k])
    inner_air = air & head
    air_depth = ndimage.distance_transform_edt(inner_air, sampling=spacing)

    # Nose tip: the most anterior skin voxel (largest row: y grows posteriorly).
    sk = np.argwhere(skin)
    tk, tr, tc = sk[np.argmax(sk[:, 1])]
    # Nostril: the deepest air (largest distance to non-air) of the nasal
    # vestibule, i.e. the head's air within 20 mm behind the nose tip,
    # 15 voxels to either side of it and 12 slices above or below it.
    box = np.zeros_like(inner_air)
    box[max(tk - 12, 0):tk + 13, tr - int(round(20.0 / sy)):tr + 1, max(tc - 15, 0):tc + 16] = True
    vest = np.argwhere(inner_air & box)
    naris_ijk = vest[np.argmax(air_depth[tuple(vest.T)])]
    naris = vox_to_world(X, naris_ijk.astype(float))
    naris_depth = float(air_depth[tuple(naris_ijk)])
    outer_need = 0.5 * NASAL_TUBES[0]["outer_diameter"] + NASAL_CLEARANCE
    # disc radius: what the air leaves around the outer tube, in 0.5 mm steps
    disc_mm = float(np.floor((naris_depth - outer_need) / 0.5) * 0.5)
    if disc_mm < 0.5:
        sys.exit("build_scenes.py: the nostril found is too narrow (%.2f mm deep)" % naris_depth)
    log("nose tip voxel %s; nostril %s, %.2f mm of air around it -> disc %.1f mm"
        % ((tk, tr, tc), naris.round(2), naris_depth, disc_mm))

    # Targets: the air of the posterior nasal cavity and sphenoid sinus
    # (chosen on the midsagittal slice: 55-80 mm behind the nostril, 5-35 mm
    # above it, within 10 mm of the midline), >= 2 mm from bone, and in a
    # straight line of sight from the nostril (the segment clears bone by the
    # outer tube's radius, the clearance and 0.5 mm): what an endoscope in
    # that nostril sees.
    lo = naris + np.array([mid_x - naris[0] - 40.0, -30.0, -20.0])
    hi = naris + np.array([mid_x - naris[0] + 40.0, 105.0, 60.0])
    corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
    ijk = corners @ Xi[:3, :3].T + Xi[:3, 3]
    i0 = np.maximum(np.floor(ijk.min(0)).astype(int), 0)
    i1 = np.minimum(np.ceil(ijk.max(0)).astype(int) + 1, np.array(vol.shape))
    crop = tuple(slice(a, b) for a, b in zip(i0, i1))
    Xc = X.copy()
    Xc[:3, 3] = vox_to_world(X, i0.astype(float))
    # Bone: CT >= 226 HU (as the skull) in the box, every connected part of
    # >= 10 voxels (the thin septum and turbinate bones are parts of their
    # own at this threshold; smaller ones are noise), enclosed voids filled.
    raw = vol[crop] >= 226
    lab, n = ndimage.label(raw)
    sizes = ndimage.sum(raw, lab, index=np.arange(1, n + 1))
    bone = np.isin(lab, 1 + np.flatnonzero(sizes >= 10))
    filled = ndimage.binary_fill_holes(bone)
    log("nasal bone: %d voxels in %d parts of >= 10 (of %d), %d void voxels filled"
        % (bone.sum(), int((sizes >= 10).sum()), n, (filled & ~bone).sum()))
    bone_dist = ndimage.distance_transform_edt(~filled, sampling=spacing)
    v, f, volume = surface(smooth(filled, 0.5), 0.5, Xc, 0.0)
    bone_path = os.path.join(out, "nasal_bone.stl")
    write_stl(bone_path, v, f)
    log("nasal bone: %d triangles, %.1f cm^3" % (len(f), volume / 1000))

    Xci = np.linalg.inv(Xc)
    cand_ijk = np.argwhere(inner_air[crop] & (bone_dist >= 2.0))
    cand = vox_to_world(Xc, cand_ijk.astype(float))
    d = cand - naris
    sel = ((d[:, 1] >= 55.0) & (d[:, 1] <= 80.0) & (d[:, 2] >= 5.0) & (d[:, 2] <= 35.0)
           & (np.abs(cand[:, 0] - mid_x) <= 10.0))
    cand = cand[sel]
    sight = segment_clearance(bone_dist, Xci, naris, cand)
    seen = cand[sight >= outer_need + 0.5]
    log("transnasal: %d candidate air voxels, %d in sight of the nostril" % (len(cand), len(seen)))
    direction = seen.mean(0) - naris
    direction /= np.linalg.norm(direction)
    rng = np.random.default_rng(SEED + 4)
    targets, _ = sample_targets(rng, [("posterior nasal cavity / sphenoid", seen)], 8)

    # Probe points away from the box's faces, where the mask is cut (the
    # mesh's cap there is half a voxel outside the cut, so depth in the cut
    # mask is not depth in the mesh): inside points in the mask without its
    # outer 3 voxels, outside points 6 voxels or more inside the box.
    core, deep = np.zeros_like(filled), np.zeros_like(filled)
    core[3:-3, 3:-3, 3:-3] = True
    deep[6:-6, 6:-6, 6:-6] = True
    summary["nasal_bone.stl"] = {
        "triangles": int(len(f)), "volume_mm3": round(volume, 1), "bone_voxels": int(filled.sum()),
        "probes": probe_points(np.random.default_rng(SEED + 5), filled & core, Xc, spacing, depth=1.5,
                               outside_in=deep)}
    region = disc_region(naris, direction, disc_mm)
    summary["skull-ct-transnasal"] = {
        "nose_tip_voxel": [int(tk), int(tr), int(tc)], "nostril_voxel": [int(c) for c in naris_ijk],
        "nostril_air_depth_mm": round(naris_depth, 3), "start": naris.round(3).tolist(),
        "direction": direction.round(6).tolist(), "candidates": int(len(cand)),
        "in_sight": int(len(seen)), "targets": targets, "region": region,
        "direction_cone": NASAL_CONE_DEG}
    log("skull-ct-transnasal: start %s, direction %s, %d targets"
        % (naris.round(1), direction.round(3), len(targets)))

    startj = start_pose(naris, direction)
    fixed = scene_json("skull-ct-transnasal-fixed", startj,
                       [{"type": "mesh", "file": rel(bone_path, scenes_dir), "name": "nasal and skull-base bone"}],
                       targets)
    fixed["robot"] = {"tubes": NASAL_TUBES}
    fixed["clearance"] = NASAL_CLEARANCE
    fixed["planner"] = dict(PLANNER, spacing=1.0)
    write_json(os.path.join(scenes_dir, "skull-ct-transnasal-fixed.json"), fixed)
    free = free_entry_variant(fixed, region, NASAL_CONE_DEG)
    free["name"] = "skull-ct-transnasal"
    write_json(os.path.join(scenes_dir, "skull-ct-transnasal.json"), free)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(here, "generated"), help="obstacle files folder")
    ap.add_argument("--scenes", default=here, help="scene files folder")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    os.makedirs(args.scenes, exist_ok=True)
    summary = {}
    build_brain(args.out, args.scenes, summary)
    build_lumen(args.out, args.scenes, summary)
    build_skull(args.out, args.scenes, summary)
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    log("wrote %s and the scenes in %s" % (args.out, args.scenes))


if __name__ == "__main__":
    main()
