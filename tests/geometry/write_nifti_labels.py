"""Writes a label volume with nibabel, as segmentation tools do: the test's
independent writer of NIfTI files (tests/geometry/test_labelmap.cpp).

    python3 write_nifti_labels.py SPEC.json OUT.nii.gz

SPEC.json: {"shape": [nx, ny, nz], "affine": 4x4 voxel -> RAS (mm),
"labels": nx*ny*nz integers, i fastest, "dtype": "int16"}. The affine goes
into both the sform and the qform (code 1, scanner), as nibabel's default.
"""
import json
import sys

import nibabel as nib
import numpy as np


def main():
    spec = json.load(open(sys.argv[1]))
    shape = tuple(spec["shape"])
    data = np.array(spec["labels"], dtype=spec.get("dtype", "int16"))
    data = data.reshape(shape[::-1]).transpose(2, 1, 0)  # i fastest -> [i, j, k]
    affine = np.array(spec["affine"], dtype=float)
    image = nib.Nifti1Image(data, affine)
    image.set_qform(affine, code=1)
    image.set_sform(affine, code=1)
    nib.save(image, sys.argv[2])


if __name__ == "__main__":
    main()
