#!/usr/bin/python3
"""Independent reachability check of an anatomy scene's targets, to tell
unreachable targets from planner failures.

    /usr/bin/python3 reachability.py SCENE.json [--margin MM]

With a straight outer tube the tip is f(q) = l1 z_B + Rz(theta2) u(l2, l3, phi),
phi = theta3 - theta2 (CONTRACT section 1), so for a target d (base frame)
theta2 and l1 follow from (l2, l3, phi) in closed form: the search is a dense
grid over those three (0.25 mm, 0.25 mm, 1 degree) instead of a 6-D sampling.
Every configuration whose tip is within the scene's tolerance is then checked
along its backbone (0.25 mm steps) against distance fields of the source voxel
masks (Euclidean distance transform, voxel centre to centre, minus half a
voxel). A target is reported

- "clear": some configuration keeps `margin` mm (default 1) beyond the
  required clearance by this approximate distance, so a valid plan exists
  unless the mask-to-surface approximation is off by more than the margin;
- "blocked": every configuration that reaches it comes closer than the
  required clearance minus `margin` (no valid plan exists, up to the same
  approximation and the grid resolution);
- "borderline": neither;
- "out of reach": no configuration of the grid reaches it at all.

Prints one line per target and the best configuration found (CONTRACT's q).
"""

import argparse
import json
import os
import sys

import numpy as np
from scipy import ndimage

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import build_scenes as bs  # noqa: E402
import nibabel as nib  # noqa: E402


def base_frame(start):
    z = np.asarray(start["direction"], float)
    z /= np.linalg.norm(z)
    x = np.asarray(start.get("reference", [1.0, 0.0, 0.0]), float)
    x = x - z * (x @ z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def arc(k, l):
    """Arc end point and rotation (about local y by k*l), vectorised over l."""
    if k == 0.0:
        return np.stack([0 * l, 0 * l, l], -1), np.broadcast_to(np.eye(3), l.shape + (3, 3))
    a = k * l
    p = np.stack([(1 - np.cos(a)) / k, 0 * l, np.sin(a) / k], -1)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(l.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 1, 1], R[..., 2, 0], R[..., 2, 2] = c, s, 1, -s, c
    return p, R


def rz(t):
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(np.shape(t) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1
    return R


class Field:
    """Approximate distance (mm) to a voxel mask, trilinear in world space."""

    def __init__(self, mask, affine, spacing):
        self.d = ndimage.distance_transform_edt(~mask, sampling=spacing) - 0.5 * min(spacing)
        self.inv = np.linalg.inv(affine)

    def __call__(self, p):
        idx = p @ self.inv[:3, :3].T + self.inv[:3, 3]
        return ndimage.map_coordinates(self.d, idx.T, order=1, mode="nearest")


def backbone_clearance(S, B, k2, k3, L1, L2, L3, need, fields, l1, l2, th2, l3, phi):
    """Smallest distance-field value minus the required clearance along the
    backbone of each configuration (0.25 mm steps)."""
    worst = np.full(len(l1), np.inf)

    def check(tube, pts):
        nonlocal worst
        for _, f in fields:
            worst = np.minimum(worst, f(pts) - need[tube])

    for s in np.linspace(0.0, 1.0, int(L1 / 0.25) + 1):
        check(0, S + np.outer(s * l1, B[:, 2]))
    base2 = S + np.outer(l1, B[:, 2])
    Rb = B @ rz(th2)  # frame at the outer tube's tip, rotated by theta2
    for s in np.linspace(0.0, 1.0, int(L2 / 0.25) + 1):
        pa, _ = arc(k2, s * l2)
        check(1, base2 + np.einsum("nij,nj->ni", Rb, pa))
    p2c, R2c = arc(k2, l2)
    Rc = Rb @ R2c @ rz(phi)
    base3 = base2 + np.einsum("nij,nj->ni", Rb, p2c)
    for s in np.linspace(0.0, 1.0, int(L3 / 0.25) + 1):
        pa, _ = arc(k3, s * l3)
        check(2, base3 + np.einsum("nij,nj->ni", Rc, pa))
    return worst


def fields_for(scene_name):
    if scene_name == "brain-deep-targets":
        aal_img = nib.load(os.path.join(bs.MRICRON, "aal.nii.gz"))
        jhu_img = nib.load(os.path.join(bs.MRICRON, "jhu189.nii.gz"))
        vent, pall, hip = bs.brain_obstacle_masks(np.asanyarray(aal_img.dataobj).astype(np.int32),
                                                  np.asanyarray(jhu_img.dataobj).astype(np.int32))
        one = (1.0, 1.0, 1.0)
        return [("lateral ventricles", Field(vent, jhu_img.affine, one)),
                ("right pallidum", Field(pall, aal_img.affine, one)),
                ("hippocampi", Field(hip, aal_img.affine, one))]
    if scene_name == "skull-ct":
        vol, X, main = bs.load_cranium()
        sx, sy, sz = main["spacing"]
        return [("skull", (vol, X, (sz, sy, sx)))]
    sys.exit("reachability.py: no masks known for scene %r" % scene_name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--margin", type=float, default=1.0)
    args = ap.parse_args()
    scene = json.load(open(args.scene))
    tubes = scene["robot"]["tubes"]
    if len(tubes) != 3 or tubes[0].get("radius_of_curvature"):
        sys.exit("reachability.py: needs three tubes, the outer one straight")
    S = np.asarray(scene["start"]["position"], float)
    B = base_frame(scene["start"])
    tol = scene["planner"]["tolerance"]
    need = [0.5 * t.get("outer_diameter", 0.0) + scene.get("clearance", 0.0) for t in tubes]
    k2, k3 = 1.0 / tubes[1]["radius_of_curvature"], 1.0 / tubes[2]["radius_of_curvature"]
    L1, L2, L3 = (t["max_length"] for t in tubes)

    fields = fields_for(scene["name"])
    if scene["name"] == "skull-ct":
        vol, X, spacing = fields[0][1]
        bone = ndimage.binary_fill_holes(bs.skull_bone(vol) & ~bs.burr_hole(vol.shape, X, S, B[:, 2]))
        fields = [("skull", Field(bone, X, spacing))]

    # u(l2, l3, phi) on the grid, in the frame after Rz(theta2).
    l2 = np.arange(0.0, L2 + 1e-9, 0.25)
    l3 = np.arange(0.0, L3 + 1e-9, 0.25)
    phi = np.radians(np.arange(0.0, 360.0, 1.0))
    G2, G3, GP = np.meshgrid(l2, l3, phi, indexing="ij")
    G2, G3, GP = G2.ravel(), G3.ravel(), GP.ravel()
    # u = p2 + Ry(k2 l2) Rz(phi) p3, written out (p2, p3 have no y part)
    a2, a3 = k2 * G2, k3 * G3
    p2x, p2z = (1 - np.cos(a2)) / k2, np.sin(a2) / k2
    p3x, p3z = (1 - np.cos(a3)) / k3, np.sin(a3) / k3
    vx, vy = np.cos(GP) * p3x, np.sin(GP) * p3x
    c2, s2 = np.cos(a2), np.sin(a2)
    u = np.stack([p2x + c2 * vx + s2 * p3z, vy, p2z - s2 * vx + c2 * p3z], -1)
    del vx, vy, c2, s2, p3x, p3z, a3
    rho_u = np.hypot(u[:, 0], u[:, 1])

    counts = {}
    for ti, t in enumerate(scene["targets"]):
        d = B.T @ (np.asarray(t, float) - S)
        rho_d = np.hypot(d[0], d[1])
        l1 = np.clip(d[2] - u[:, 2], 0.0, L1)
        err = np.hypot(rho_u - rho_d, d[2] - u[:, 2] - l1)
        cand = np.flatnonzero(err <= tol)
        found = len(cand)
        if found > 20000:  # a seeded subset of a dense grid still covers the set
            cand = np.sort(np.random.default_rng(ti).choice(cand, 20000, replace=False))
        if len(cand) == 0:
            status, best = "out of reach", None
        else:
            th2_all = np.mod(np.arctan2(d[1], d[0]) - np.arctan2(u[cand, 1], u[cand, 0]), 2 * np.pi)
            worst = np.full(len(cand), np.inf)
            for lo in range(0, len(cand), 2000):  # chunks bound the memory
                sl = slice(lo, lo + 2000)
                worst[sl] = backbone_clearance(S, B, k2, k3, L1, L2, L3, need, fields,
                                               l1[cand[sl]], G2[cand[sl]], th2_all[sl],
                                               G3[cand[sl]], GP[cand[sl]])
            th2 = th2_all
            b = int(np.argmax(worst))
            best = (float(worst[b]), [float(l1[cand[b]]), 0.0, float(G2[cand[b]]), float(th2[b]),
                                      float(G3[cand[b]]), float(np.mod(th2[b] + GP[cand[b]], 2 * np.pi))])
            status = ("clear" if best[0] >= args.margin else
                      "blocked" if best[0] < -args.margin else "borderline")
        counts[status] = counts.get(status, 0) + 1
        extra = "" if best is None else "  best clearance %+.2f mm at q = %s" % (
            best[0], ", ".join("%.3f" % v for v in best[1]))
        print("target %2d %s: %s (%d configurations within %.2f mm)%s"
              % (ti, t, status, found, tol, extra), flush=True)
    print("summary: " + ", ".join("%s %d" % kv for kv in sorted(counts.items())))


if __name__ == "__main__":
    main()
