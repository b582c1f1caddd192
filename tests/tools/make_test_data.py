#!/usr/bin/python3
"""Makes the test data of the volume readers, with tools independent of OrthoGuide's C++ code.

    /usr/bin/python3 tests/tools/make_test_data.py OUTDIR

Writes into OUTDIR only (idempotent: a stamp file skips the work when nothing changed):

  sample_dicom/                 the sample case (Cranium.inv3) as a CT series, one file per slice,
                                shuffled names, some in a subfolder, plus a non-DICOM README.txt
  sample_dicom_expected.json    geometry (LPS) and a summary of the volume as og must read it
  sample_dicom_expected.raw     the expected int16 voxels, little endian, i (column) fastest
  oblique_dicom/ + oblique_dicom_expected.json
                                a small synthetic oblique CT series (rows != cols, signed pixels,
                                rescale slope 2) with its expected HU values
  enhanced_ct.dcm               the same volume as one Enhanced CT multi-frame file (functional
                                groups, frames in reverse order); expected: oblique_dicom_expected.json
  ct_small_expected.json        HU values pydicom computes for pydicom's CT_small.dcm, and the
                                compressed / big-endian variants of MR_small.dcm with the values of
                                their uncompressed twin
  nifti/ + nifti/expected.json  NIfTI files written with nibabel (sform, qform, .nii.gz, big
                                endian, every supported datatype with scaling, the sample)
  bad/ + bad/expected.json      broken inputs, each with the word its error message must contain

Needs the Debian Python modules (pydicom, numpy, nibabel): run it with /usr/bin/python3.
The sample case is $OG_SAMPLE_CASE or ${XDG_CACHE_HOME:-$HOME/.cache}/orthoguide/samples/Cranium.inv3.
"""
import gzip
import hashlib
import json
import math
import os
import plistlib
import random
import shutil
import struct
import sys
import tarfile

import numpy as np

try:
    import nibabel as nib
    import pydicom
    import pydicom.data
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
except ImportError as e:  # pragma: no cover
    sys.exit(f"make_test_data: {e}; run this script with /usr/bin/python3 (Debian's python3-pydicom, "
             "python3-nibabel)")

GENERATOR_VERSION = "3"  # bump when the output changes without the script's text changing
CT_IMAGE_STORAGE = "1.2.840.10008.5.1.4.1.1.2"
UID_ROOT = "1.2.826.0.1.3680043.8.498."  # pydicom's UID root; UIDs below are derived deterministically


def uid(*parts):
    return generate_uid(prefix=UID_ROOT, entropy_srcs=["orthoguide-test-data"] + [str(p) for p in parts])


def sample_path():
    p = os.environ.get("OG_SAMPLE_CASE")
    if p:
        return p
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(cache, "orthoguide", "samples", "Cranium.inv3")


def read_inv3(path):
    """Returns (matrix [slices, rows, cols] int16, spacing [col, row, slice])."""
    with tarfile.open(path, "r:*") as tar:
        members = {os.path.basename(m.name): m for m in tar.getmembers() if m.isfile()}
        if "main.plist" not in members:
            raise RuntimeError(f"{path}: no main.plist inside")
        plist = plistlib.loads(tar.extractfile(members["main.plist"]).read())
        mat = plist["matrix"]
        if mat.get("dtype", "int16") != "int16":
            raise RuntimeError(f"{path}: matrix dtype {mat.get('dtype')} is not int16")
        shape = tuple(int(s) for s in mat["shape"])
        raw = tar.extractfile(members[os.path.basename(mat["filename"])]).read()
    data = np.frombuffer(raw, dtype="<i2")
    if data.size != shape[0] * shape[1] * shape[2]:
        raise RuntimeError(f"{path}: matrix.dat holds {data.size} values, shape {shape} needs more")
    return data.reshape(shape).astype(np.int16), [float(s) for s in plist["spacing"]]


# ------------------------------------------------------------------------------------------------
# DICOM writing


def ds_str(x):
    """A DICOM DS string (at most 16 characters) for x."""
    for digits in range(10, 0, -1):
        s = f"{x:.{digits}f}".rstrip("0").rstrip(".")
        if s in ("-0", ""):
            s = "0"
        if len(s) <= 16:
            return s
    raise ValueError(x)


def ds_val(x):
    return float(ds_str(x))


def write_ct_slice(filename, *, pixels, ipp, iop, pixel_spacing, series_uid, study_uid, frame_uid,
                   sop_uid, instance, description, slope=1.0, intercept=-1024.0, bits_stored=None,
                   signed=False, slice_thickness=1.5, series_number=1, patient=("Anonymous^Sample", "OG-0001"),
                   extra=None):
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = CT_IMAGE_STORAGE
    meta.MediaStorageSOPInstanceUID = sop_uid
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.ImplementationClassUID = UID_ROOT + "1"
    meta.ImplementationVersionName = "OG_TESTDATA"
    ds = FileDataset(filename, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.is_little_endian = True
    ds.is_implicit_VR = False
    ds.SpecificCharacterSet = "ISO_IR 100"
    ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL"]
    ds.SOPClassUID = CT_IMAGE_STORAGE
    ds.SOPInstanceUID = sop_uid
    ds.StudyDate = "20120914"
    ds.SeriesDate = "20120914"
    ds.StudyTime = "120000"
    ds.AccessionNumber = ""
    ds.Modality = "CT"
    ds.Manufacturer = "OrthoGuide test data"
    ds.ReferringPhysicianName = ""
    ds.StudyDescription = "OrthoGuide reader tests"
    ds.SeriesDescription = description
    ds.PatientName = patient[0]
    ds.PatientID = patient[1]
    ds.PatientBirthDate = ""
    ds.PatientSex = "O"
    ds.BodyPartExamined = "HEAD"
    ds.SliceThickness = ds_str(slice_thickness)
    ds.KVP = "120"
    ds.PatientPosition = "HFS"
    ds.StudyInstanceUID = study_uid
    ds.SeriesInstanceUID = series_uid
    ds.StudyID = "1"
    ds.SeriesNumber = series_number
    ds.InstanceNumber = instance
    ds.ImagePositionPatient = [ds_str(v) for v in ipp]
    ds.ImageOrientationPatient = [ds_str(v) for v in iop]
    ds.FrameOfReferenceUID = frame_uid
    ds.PositionReferenceIndicator = ""
    normal = np.cross(np.array(iop[:3], float), np.array(iop[3:], float))
    ds.SliceLocation = ds_str(float(np.dot(np.array(ipp, float), normal)))
    rows, cols = pixels.shape
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.Rows = rows
    ds.Columns = cols
    ds.PixelSpacing = [ds_str(pixel_spacing[0]), ds_str(pixel_spacing[1])]  # row spacing \ column spacing
    ds.BitsAllocated = 16
    ds.BitsStored = bits_stored or 16
    ds.HighBit = ds.BitsStored - 1
    ds.PixelRepresentation = 1 if signed else 0
    ds.WindowCenter = "40"
    ds.WindowWidth = "400"
    ds.RescaleIntercept = ds_str(intercept)
    ds.RescaleSlope = ds_str(slope)
    ds.RescaleType = "HU"
    if extra:
        for k, v in extra.items():
            setattr(ds, k, v)
    arr = np.ascontiguousarray(pixels.astype("<i2" if signed else "<u2"))
    ds.PixelData = arr.tobytes()
    ds.save_as(filename, write_like_original=False)


def write_series(folder, slices, *, ipps, iop, pixel_spacing, description, key, names=None, **kw):
    """slices: list of 2D stored-value arrays [rows, cols]. Returns the series UID."""
    os.makedirs(folder, exist_ok=True)
    series_uid, study_uid, frame_uid = uid(key, "series"), uid(key, "study"), uid(key, "frame")
    for n, (px, ipp) in enumerate(zip(slices, ipps)):
        name = names[n] if names else f"IM{n:04d}.dcm"
        path = os.path.join(folder, name)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_ct_slice(path, pixels=px, ipp=ipp, iop=iop, pixel_spacing=pixel_spacing, series_uid=series_uid,
                       study_uid=study_uid, frame_uid=frame_uid, sop_uid=uid(key, "sop", n), instance=n + 1,
                       description=description, **kw)
    return series_uid


def geometry_json(dims, spacing, origin, direction):
    """direction: 3x3, columns = i, j, k axes (LPS); stored row-major."""
    return {
        "dims": [int(d) for d in dims],
        "spacing": [float(s) for s in spacing],
        "origin": [float(o) for o in origin],
        "direction": [[float(direction[r][c]) for c in range(3)] for r in range(3)],
        "direction_layout": "row-major 3x3; its columns are the i, j, k axes in LPS",
    }


def summary_json(vol_kji):
    """vol_kji: int array [k, j, i]. Sum, min, max and a few voxels keyed 'i,j,k'."""
    nz, ny, nx = vol_kji.shape
    rng = random.Random(1234)
    picks = [(0, 0, 0), (nx - 1, ny - 1, nz - 1), (nx // 2, ny // 2, nz // 2), (nx - 1, 0, 0), (0, ny - 1, 0),
             (0, 0, nz - 1)]
    picks += [(rng.randrange(nx), rng.randrange(ny), rng.randrange(nz)) for _ in range(20)]
    return {
        "sum": int(vol_kji.astype(np.int64).sum()),
        "min": int(vol_kji.min()),
        "max": int(vol_kji.max()),
        "voxels": {f"{i},{j},{k}": int(vol_kji[k, j, i]) for i, j, k in picks},
    }


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)
        f.write("\n")


# ------------------------------------------------------------------------------------------------
# The sample as DICOM


SAMPLE_IOP = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]  # axial, head first supine: i -> patient left, j -> posterior
SAMPLE_ORIGIN = [-122.0, -110.5, -80.0]      # IPP of the most inferior slice (k = 0)


def make_sample_dicom(out, matrix, spacing):
    """matrix [slices, rows, cols]; slice s of the InVesalius matrix goes to z = -80 + 1.5 s, so the
    volume og reads (sorted along the normal, ascending) is the matrix in its own index order."""
    nz, ny, nx = matrix.shape
    col_sp, row_sp, slice_sp = ds_val(spacing[0]), ds_val(spacing[1]), ds_val(spacing[2])
    folder = os.path.join(out, "sample_dicom")
    lo, hi = int(matrix.min()), int(matrix.max())
    intercept = -1024
    if lo + 1024 >= 0 and hi + 1024 < 4096:
        signed, bits, stored = False, 12, matrix.astype(np.int32) + 1024
    else:  # does not fit 12 unsigned bits: keep HU, signed 16 bits
        signed, bits, stored, intercept = True, 16, matrix.astype(np.int32), 0
    rng = random.Random(42)
    order = list(range(nz))
    rng.shuffle(order)
    # Shuffled names, some in a subfolder; instance numbers run opposite to the positions so a
    # reader that sorts by file name or instance number gets it wrong.
    names = {}
    for rank, s in enumerate(order):
        sub = "more/" if rank % 3 == 0 else ""
        names[s] = f"{sub}CT{rng.randrange(16**6):06X}_{rank:03d}"
    series_uid = uid("sample", "series")
    study_uid, frame_uid = uid("sample", "study"), uid("sample", "frame")
    description = "Cranium sample CT (synthetic DICOM)"
    for s in range(nz):
        ipp = [SAMPLE_ORIGIN[0], SAMPLE_ORIGIN[1], SAMPLE_ORIGIN[2] + s * slice_sp]
        path = os.path.join(folder, names[s])
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_ct_slice(path, pixels=stored[s], ipp=ipp, iop=SAMPLE_IOP, pixel_spacing=[row_sp, col_sp],
                       series_uid=series_uid, study_uid=study_uid, frame_uid=frame_uid,
                       sop_uid=uid("sample", "sop", s), instance=nz - s, description=description,
                       intercept=intercept, bits_stored=bits, signed=signed, slice_thickness=slice_sp,
                       patient=("Sample^Cranium", "OG-SAMPLE-0001"))
    with open(os.path.join(folder, "README.txt"), "w") as f:
        f.write("Not DICOM: the reader must skip this file.\n")

    # Check what was written by reading it back with pydicom, sorted by position.
    back = []
    for root, _, files in os.walk(folder):
        for fn in files:
            if fn.endswith(".txt"):
                continue
            d = pydicom.dcmread(os.path.join(root, fn))
            back.append((float(d.ImagePositionPatient[2]), d.pixel_array.astype(np.int32) * float(d.RescaleSlope)
                         + float(d.RescaleIntercept)))
    back.sort(key=lambda t: t[0])
    vol = np.stack([b[1] for b in back]).astype(np.int16)
    assert np.array_equal(vol, matrix), "pydicom does not read back the sample series"

    direction = np.column_stack([SAMPLE_IOP[:3], SAMPLE_IOP[3:], np.cross(SAMPLE_IOP[:3], SAMPLE_IOP[3:])])
    expected = geometry_json([nx, ny, nz], [col_sp, row_sp, slice_sp], SAMPLE_ORIGIN, direction)
    expected.update(summary_json(matrix))
    expected.update({"folder": folder, "raw": os.path.join(out, "sample_dicom_expected.raw"),
                     "raw_layout": "int16 little endian, i (column) fastest, then j (row), then k (slice)",
                     "series_uid": series_uid, "series_description": description, "modality": "CT",
                     "patient_name": "Sample^Cranium", "patient_id": "OG-SAMPLE-0001", "image_count": nz,
                     "stored": {"signed": signed, "bits_stored": bits, "rescale_intercept": intercept,
                                "rescale_slope": 1}})
    write_json(os.path.join(out, "sample_dicom_expected.json"), expected)
    matrix.astype("<i2").tofile(os.path.join(out, "sample_dicom_expected.raw"))
    return expected


def rotation(ax_deg, ay_deg, az_deg):
    ax, ay, az = (math.radians(a) for a in (ax_deg, ay_deg, az_deg))
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def make_oblique_dicom(out):
    """5 slices of 6 rows x 8 columns, oblique, row spacing 0.6, column spacing 0.8, slices 2 mm apart,
    signed stored values, HU = 2 * stored - 30. Files are named against the position order."""
    folder = os.path.join(out, "oblique_dicom")
    rows, cols, nz = 6, 8, 5
    r = rotation(10, -15, 20)
    iop = [ds_val(v) for v in list(r[:, 0]) + list(r[:, 1])]
    row_cos, col_cos = np.array(iop[:3]), np.array(iop[3:])
    normal = np.cross(row_cos, col_cos)
    origin = np.array([12.5, -40.25, 33.0])
    gap = 2.0
    ipps = [[ds_val(v) for v in origin + k * gap * normal] for k in range(nz)]
    rng = np.random.default_rng(7)
    stored = rng.integers(-500, 500, size=(nz, rows, cols)).astype(np.int16)
    stored[0, 0, 0], stored[0, 0, cols - 1], stored[0, rows - 1, 0] = 1, 2, 3  # corners tell i from j
    hu = stored.astype(np.int32) * 2 - 30
    names = [f"slice_{nz - k}.dcm" for k in range(nz)]  # k = 0 is the last name
    series_uid = write_series(folder, list(stored), ipps=ipps, iop=iop, pixel_spacing=[0.6, 0.8],
                              description="Oblique synthetic", key="oblique", names=names, slope=2.0,
                              intercept=-30.0, signed=True, slice_thickness=2.0,
                              patient=("Oblique^Test", "OG-OBLIQUE"))
    # Positions as written (DS strings) decide the expected geometry.
    d0 = pydicom.dcmread(os.path.join(folder, names[0]))
    ipp0 = [float(v) for v in d0.ImagePositionPatient]
    dists = [float(np.dot(np.array(p), normal)) for p in ipps]
    spacing_z = (dists[-1] - dists[0]) / (nz - 1)
    expected = geometry_json([cols, rows, nz], [0.8, 0.6, spacing_z], ipp0,
                             np.column_stack([row_cos, col_cos, normal]))
    expected.update({"folder": folder, "series_uid": series_uid, "modality": "CT",
                     "series_description": "Oblique synthetic", "patient_name": "Oblique^Test",
                     "patient_id": "OG-OBLIQUE", "values": [int(v) for v in hu.ravel()],
                     "values_layout": "HU, i (column) fastest"})
    write_json(os.path.join(out, "oblique_dicom_expected.json"), expected)
    make_enhanced_ct(os.path.join(out, "enhanced_ct.dcm"), stored, ipps, iop, [0.6, 0.8], slope=2.0, intercept=-30.0)


# One object, three acquisitions: axial, sagittal and coronal series of the same analytic scene in
# LPS (four 3 mm balls of 1000 HU in air), each on its own grid, with a few voxels tagged by unique
# values whose LPS centre pydicom's geometry fixes. A reader must map every series' voxels to the
# same LPS points.
REFORMAT_MARKERS_LPS = [(-10.0, 5.0, 12.0), (14.0, -8.0, 3.0), (2.0, 16.0, -9.0), (-6.0, -12.0, -4.0)]
REFORMAT_SERIES = {
    # row cosine (along a row: increasing column), column cosine (increasing row), [row spacing,
    # column spacing] (DICOM PixelSpacing order), slice gap, slices written in reverse position order?
    "axial": ((1, 0, 0), (0, 1, 0), (0.8, 0.8), 1.5, False),
    "sagittal": ((0, 1, 0), (0, 0, -1), (0.9, 0.7), 1.2, True),
    "coronal": ((1, 0, 0), (0, 0, -1), (1.0, 0.6), 1.3, True),
}


def make_reformat_dicom(out):
    half = 24.0  # the scene spans [-24, 24] mm on every LPS axis
    expected = {"markers_lps": [list(m) for m in REFORMAT_MARKERS_LPS], "marker_radius_mm": 3.0, "series": {}}
    for n, (name, (row_cos, col_cos, (row_sp, col_sp), gap, reverse)) in enumerate(REFORMAT_SERIES.items()):
        row_cos, col_cos = np.array(row_cos, float), np.array(col_cos, float)
        normal = np.cross(row_cos, col_cos)
        cols, rows, nz = int(2 * half / col_sp) + 1, int(2 * half / row_sp) + 1, int(2 * half / gap) + 1
        # The first voxel at the scene's corner along each of the series' axes.
        corner = -half * (row_cos + col_cos + normal)
        ipps = [corner + k * gap * normal for k in range(nz)]
        c, r = np.meshgrid(np.arange(cols), np.arange(rows))  # [rows, cols]
        slices, tags = [], []
        rng = random.Random(100 + n)
        for k in range(nz):
            p = ipps[k][None, None, :] + c[..., None] * col_sp * row_cos + r[..., None] * row_sp * col_cos
            hu = np.full((rows, cols), -1000, np.int32)
            for m in REFORMAT_MARKERS_LPS:
                hu[np.linalg.norm(p - np.array(m), axis=-1) <= 3.0] = 1000
            # Two tagged voxels in every fourth slice, in the air far from the balls.
            if k % 4 == 0:
                for t in range(2):
                    while True:
                        rr, cc = rng.randrange(rows), rng.randrange(cols)
                        q = p[rr, cc]
                        if all(np.linalg.norm(q - np.array(m)) > 6.0 for m in REFORMAT_MARKERS_LPS):
                            break
                    value = 1500 + len(tags)
                    hu[rr, cc] = value
                    tags.append({"lps": [float(v) for v in q], "hu": value})
            slices.append((hu + 1024).astype(np.uint16))
        folder = os.path.join(out, "reformat_dicom", name)
        order = list(reversed(range(nz))) if reverse else list(range(nz))
        iop = [float(v) for v in list(row_cos) + list(col_cos)]
        write_series(folder, [slices[k] for k in order], ipps=[[float(v) for v in ipps[k]] for k in order], iop=iop,
                     pixel_spacing=[row_sp, col_sp], description=f"Reformat {name}", key=f"reformat-{name}",
                     slice_thickness=gap, patient=("Reformat^Test", "OG-REFORMAT"))
        # Read back with pydicom: each tagged voxel's centre from the file's own IPP and IOP.
        by_value = {}
        for fn in sorted(os.listdir(folder)):
            d = pydicom.dcmread(os.path.join(folder, fn))
            ipp = np.array([float(v) for v in d.ImagePositionPatient])
            o = np.array([float(v) for v in d.ImageOrientationPatient])
            sp = [float(v) for v in d.PixelSpacing]
            hu = d.pixel_array.astype(np.int32) + int(float(d.RescaleIntercept))
            for rr, cc in zip(*np.nonzero(hu >= 1500)):
                by_value[int(hu[rr, cc])] = ipp + cc * sp[1] * o[:3] + rr * sp[0] * o[3:]
        for t in tags:
            assert np.allclose(by_value[t["hu"]], t["lps"], atol=1e-4), f"{name}: tag {t['hu']} is not where it was put"
        expected["series"][name] = {"folder": folder, "tags": tags, "dims": [cols, rows, nz],
                                    "spacing": [col_sp, row_sp, gap]}
    write_json(os.path.join(out, "reformat_dicom_expected.json"), expected)


def make_enhanced_ct(path, stored, ipps, iop, pixel_spacing, slope, intercept):
    """The oblique series as one Enhanced CT multi-frame file, frames in reverse position order."""
    from pydicom.sequence import Sequence
    from pydicom.dataset import Dataset
    sop_class = "1.2.840.10008.5.1.4.1.1.2.1"  # Enhanced CT Image Storage
    sop_uid = uid("enhanced", "sop")
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = sop_class
    meta.MediaStorageSOPInstanceUID = sop_uid
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.ImplementationClassUID = UID_ROOT + "1"
    ds = FileDataset(path, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.is_little_endian = True
    ds.is_implicit_VR = False
    ds.SOPClassUID = sop_class
    ds.SOPInstanceUID = sop_uid
    ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL", "NONE"]
    ds.Modality = "CT"
    ds.SeriesDescription = "Oblique synthetic (enhanced multi-frame)"
    ds.PatientName = "Oblique^Test"
    ds.PatientID = "OG-OBLIQUE"
    ds.StudyInstanceUID = uid("enhanced", "study")
    ds.SeriesInstanceUID = uid("enhanced", "series")
    ds.FrameOfReferenceUID = uid("oblique", "frame")
    ds.SeriesNumber = 1
    ds.InstanceNumber = 1
    ds.ContentDate = "20120914"
    ds.ContentTime = "120000"
    nz, rows, cols = stored.shape
    ds.NumberOfFrames = nz
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.Rows, ds.Columns = rows, cols
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
    shared = Dataset()
    pm = Dataset()
    pm.PixelSpacing = [ds_str(v) for v in pixel_spacing]
    pm.SliceThickness = "2"
    shared.PixelMeasuresSequence = Sequence([pm])
    po = Dataset()
    po.ImageOrientationPatient = [ds_str(v) for v in iop]
    shared.PlaneOrientationSequence = Sequence([po])
    pv = Dataset()
    pv.RescaleIntercept = ds_str(intercept)
    pv.RescaleSlope = ds_str(slope)
    pv.RescaleType = "HU"
    shared.PixelValueTransformationSequence = Sequence([pv])
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    order = list(range(nz))[::-1]
    per_frame = []
    for n, k in enumerate(order):
        fg = Dataset()
        pp = Dataset()
        pp.ImagePositionPatient = [ds_str(v) for v in ipps[k]]
        fg.PlanePositionSequence = Sequence([pp])
        fc = Dataset()
        fc.InStackPositionNumber = k + 1
        fc.DimensionIndexValues = [1, k + 1]
        fg.FrameContentSequence = Sequence([fc])
        per_frame.append(fg)
    ds.PerFrameFunctionalGroupsSequence = Sequence(per_frame)
    ds.PixelData = np.ascontiguousarray(stored[order].astype("<i2")).tobytes()
    ds.save_as(path, write_like_original=False)


def pydicom_hu(ds):
    arr = ds.pixel_array.astype(np.float64)
    slope = float(ds.get("RescaleSlope", 1) or 1)
    inter = float(ds.get("RescaleIntercept", 0) or 0)
    return np.rint(arr * slope + inter).astype(np.int64)


def make_ct_small(out):
    path = pydicom.data.get_testdata_file("CT_small.dcm")
    ds = pydicom.dcmread(path)
    hu = pydicom_hu(ds)
    ps = [float(v) for v in ds.PixelSpacing]
    iop = [float(v) for v in ds.ImageOrientationPatient]
    sz = float(ds.get("SpacingBetweenSlices") or ds.get("SliceThickness") or 1.0)
    direction = np.column_stack([iop[:3], iop[3:], np.cross(iop[:3], iop[3:])])
    expected = {"path": path, "rows": int(ds.Rows), "columns": int(ds.Columns),
                "ipp": [float(v) for v in ds.ImagePositionPatient], "iop": iop, "pixel_spacing": ps,
                "modality": str(ds.Modality), "series_uid": str(ds.SeriesInstanceUID),
                "patient_name": str(ds.PatientName), "patient_id": str(ds.PatientID),
                "values": [int(v) for v in hu.ravel()], "values_layout": "HU, i (column) fastest"}
    expected.update(geometry_json([ds.Columns, ds.Rows, 1], [ps[1], ps[0], sz], expected["ipp"], direction))

    twin_path = pydicom.data.get_testdata_file("MR_small.dcm")
    twin = pydicom.dcmread(twin_path)
    twin_hu = pydicom_hu(twin)
    variants = []
    for name in ["MR_small_RLE.dcm", "MR_small_jpeg_ls_lossless.dcm", "MR_small_jp2klossless.dcm",
                 "MR_small_bigendian.dcm", "MR_small_expb.dcm", "MR_small_implicit.dcm"]:
        p = pydicom.data.get_testdata_file(name)
        if not p or not os.path.exists(p):
            continue
        d = pydicom.dcmread(p, stop_before_pixels=True)
        variants.append({"path": p, "transfer_syntax": str(d.file_meta.TransferSyntaxUID),
                         "transfer_syntax_name": d.file_meta.TransferSyntaxUID.name})
    tps = [float(v) for v in twin.PixelSpacing]
    tiop = [float(v) for v in twin.ImageOrientationPatient]
    expected["mr_small"] = {"twin": twin_path, "variants": variants,
                            "values": [int(v) for v in twin_hu.ravel()]}
    expected["mr_small"].update(geometry_json(
        [twin.Columns, twin.Rows, 1],
        [tps[1], tps[0], float(twin.get("SpacingBetweenSlices") or twin.get("SliceThickness") or 1.0)],
        [float(v) for v in twin.ImagePositionPatient], np.column_stack([tiop[:3], tiop[3:], np.cross(tiop[:3], tiop[3:])])))
    write_json(os.path.join(out, "ct_small_expected.json"), expected)


# ------------------------------------------------------------------------------------------------
# NIfTI

RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0, 1.0])


def lps_geometry(affine_ras, dims):
    a = RAS_TO_LPS @ np.asarray(affine_ras, dtype=np.float64)
    m = a[:3, :3]
    spacing = np.linalg.norm(m, axis=0)
    return geometry_json(dims, spacing, a[:3, 3], m / spacing)


def nifti_header_bytes(path):
    raw = open(path, "rb").read()
    return gzip.decompress(raw) if path.endswith(".gz") else raw


def patch_nifti(path, offset, fmt, value, endian="<"):
    """Overwrites one header field of an uncompressed .nii."""
    with open(path, "r+b") as f:
        f.seek(offset)
        f.write(struct.pack(endian + fmt, *(value if isinstance(value, (list, tuple)) else [value])))


SYN_DIMS = (5, 4, 3)  # nx, ny, nz


def synthetic_hu():
    """int16 values v = 4 n - 100 with n the i-fastest voxel number; as a [i, j, k] array."""
    nx, ny, nz = SYN_DIMS
    n = np.arange(nx * ny * nz, dtype=np.int64)
    return (4 * n - 100).reshape((nz, ny, nx)).transpose(2, 1, 0)  # [i, j, k]


def flat(vol_ijk):
    return [int(v) for v in np.asarray(vol_ijk).transpose(2, 1, 0).ravel()]


def make_nifti(out, matrix, sample_geo):
    folder = os.path.join(out, "nifti")
    os.makedirs(folder, exist_ok=True)
    hu = synthetic_hu()
    entries = []

    def add(name, img, expected_affine, values=None, check=True, **extra):
        path = os.path.join(folder, name)
        nib.save(img, path)
        back = nib.load(path)
        if check:  # nibabel's own reading agrees with what we expect
            assert np.allclose(np.rint(back.get_fdata()).reshape(SYN_DIMS), hu), name
        e = {"file": path}
        e.update(lps_geometry(expected_affine, SYN_DIMS))
        e["values"] = flat(hu) if values is None else values
        e.update(extra)
        entries.append(e)
        return path

    # Oblique sform only (qform_code 0), spacing 0.8 x 1.1 x 2.5.
    r = rotation(25, -10, 35)
    a_sform = np.eye(4)
    a_sform[:3, :3] = r @ np.diag([0.8, 1.1, 2.5])
    a_sform[:3, 3] = [-20.5, 14.0, 7.25]
    img = nib.Nifti1Image(hu.astype(np.int16), None)
    img.set_sform(a_sform, code=2)
    img.set_qform(None, code=0)
    add("sform_oblique.nii", img, img.header.get_sform(), geometry_source="sform")

    # qform only, with a mirrored axis (qfac = -1), gzipped.
    a_q = np.eye(4)
    a_q[:3, :3] = rotation(-5, 30, 60) @ np.diag([1.2, 0.9, 3.0]) @ np.diag([1, 1, -1])
    a_q[:3, 3] = [100.0, -50.0, 25.5]
    img = nib.Nifti1Image(hu.astype(np.int16), None)
    img.set_qform(a_q, code=1)
    img.set_sform(None, code=0)
    p = add("qform_only_mirrored.nii.gz", img, img.header.get_qform(), geometry_source="qform")
    assert nib.load(p).header["pixdim"][0] == -1.0 and nib.load(p).header["sform_code"] == 0

    # Both set and different: sform wins.
    a_other = np.diag([2.0, 2.0, 2.0, 1.0])
    img = nib.Nifti1Image(hu.astype(np.int16), None)
    img.set_qform(a_other, code=1)
    img.set_sform(a_sform, code=1)
    add("sform_and_qform.nii.gz", img, img.header.get_sform(), geometry_source="sform")

    # Neither: pixdim scaling only (nibabel always writes an sform, so the codes are patched to 0).
    img = nib.Nifti1Image(hu.astype(np.int16), np.diag([0.5, 0.75, 1.25, 1.0]))
    p = add("no_transform.nii", img, np.diag([0.5, 0.75, 1.25, 1.0]), geometry_source="pixdim")
    patch_nifti(p, 252, "hh", (0, 0))
    h = nib.load(p).header
    assert h["qform_code"] == 0 and h["sform_code"] == 0 and list(h["pixdim"][1:4]) == [0.5, 0.75, 1.25]

    # Big endian.
    hdr = nib.Nifti1Header(endianness=">")
    img = nib.Nifti1Image(hu.astype(">i2"), a_sform, header=hdr)
    img.set_sform(a_sform, code=1)
    p = add("big_endian.nii", img, img.header.get_sform(), geometry_source="sform")
    assert struct.unpack(">i", nifti_header_bytes(p)[:4])[0] == 348, "not big endian"

    # 4-D with a single volume.
    img = nib.Nifti1Image(hu.astype(np.int16)[..., None], a_sform)
    add("singleton_4d.nii.gz", img, img.header.get_sform(), geometry_source="sform")

    # Every datatype, stored values chosen so that stored * slope + inter = hu (float64: rounding).
    dtype_cases = [
        ("uint8", np.uint8, 1.0, -100.0, lambda v: v + 100),
        ("int8", np.int8, 2.0, 18.0, lambda v: (v - 18) // 2),
        ("int16", np.int16, 0.0, 0.0, lambda v: v),  # slope 0: no scaling
        ("uint16", np.uint16, 1.0, -1024.0, lambda v: v + 1024),
        ("int32", np.int32, 0.5, 0.0, lambda v: v * 2),
        ("float32", np.float32, 0.5, -20.0, lambda v: 2 * v + 40),
        ("float64", np.float64, 0.0, 0.0, lambda v: v + 0.25),  # rounds to v
    ]
    for name, dt, slope, inter, fwd in dtype_cases:
        stored = fwd(hu.astype(np.float64) if dt in (np.float32, np.float64) else hu).astype(dt)
        assert np.array_equal(np.rint(stored.astype(np.float64) * (slope or 1.0) + inter), hu), name
        img = nib.Nifti1Image(stored, a_sform)
        img.set_data_dtype(dt)
        path = os.path.join(folder, f"dtype_{name}.nii")
        nib.save(img, path)
        # nibabel writes unscaled data; put the scaling we want into the header ourselves.
        patch_nifti(path, 112, "ff", (slope, inter))
        back = nib.load(path)
        assert back.get_data_dtype() == np.dtype(dt).newbyteorder("<") or back.get_data_dtype() == dt, name
        assert np.array_equal(np.rint(back.get_fdata()), hu), name
        e = {"file": path, "datatype": name, "scl_slope": slope, "scl_inter": inter, "values": flat(hu)}
        e.update(lps_geometry(back.header.get_sform(), SYN_DIMS))
        entries.append(e)

    # The sample, with the affine of its DICOM geometry (LPS -> RAS).
    a_lps = np.eye(4)
    d = np.array(sample_geo["direction"])
    a_lps[:3, :3] = d @ np.diag(sample_geo["spacing"])
    a_lps[:3, 3] = sample_geo["origin"]
    a_ras = RAS_TO_LPS @ a_lps
    img = nib.Nifti1Image(matrix.transpose(2, 1, 0), a_ras)  # [i, j, k]
    img.set_data_dtype(np.int16)
    path = os.path.join(folder, "sample.nii.gz")
    nib.save(img, path)
    e = {"file": path, "raw": sample_geo["raw"], "sum": sample_geo["sum"]}
    e.update(lps_geometry(nib.load(path).header.get_sform(), sample_geo["dims"]))
    entries.append(e)
    write_json(os.path.join(folder, "expected.json"), {"files": entries})


# ------------------------------------------------------------------------------------------------
# Broken inputs


def make_bad(out):
    folder = os.path.join(out, "bad")
    os.makedirs(folder, exist_ok=True)
    cases = []

    def case(name, words, kind, **extra):
        """words: what the error message must contain besides the name (a string or a list)."""
        e = {"path": os.path.join(folder, name), "name": name, "words": [words] if isinstance(words, str) else words,
             "reader": kind}
        e.update(extra)
        cases.append(e)

    hu = synthetic_hu()
    good = os.path.join(folder, "good.nii")
    nib.save(nib.Nifti1Image(hu.astype(np.int16), np.eye(4)), good)
    good_bytes = open(good, "rb").read()
    os.remove(good)

    def nii(name, data, word):
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data)
        case(name, word, "nifti")

    nii("truncated_header.nii", good_bytes[:200], "truncated")
    nii("truncated_data.nii", good_bytes[:352 + 50], "truncated")
    gz = gzip.compress(good_bytes, mtime=0)
    corrupt = bytearray(gz)
    for n in range(20, min(60, len(corrupt) - 8)):
        corrupt[n] ^= 0x5A
    nii("corrupt_gzip.nii.gz", bytes(corrupt), "gzip")
    nii("truncated_gzip.nii.gz", gz[: len(gz) // 2], "truncated")
    nii("bad_magic.nii", good_bytes[:344] + b"xy1\0" + good_bytes[348:], "magic")
    nii("not_nifti.nii", b"hello, this is not a NIfTI file at all" * 20, "NIfTI")

    def patched(name, offset, fmt, value, word):
        path = os.path.join(folder, name)
        with open(path, "wb") as f:
            f.write(good_bytes)
        patch_nifti(path, offset, fmt, value)
        case(name, word, "nifti")

    patched("bad_dims.nii", 40, "8h", (3, 5, 0, 3, 1, 1, 1, 1), "dim")
    patched("negative_dims.nii", 40, "8h", (3, 5, -4, 3, 1, 1, 1, 1), "dim")
    patched("bad_pixdim.nii", 76, "8f", (1.0, 1.0, 0.0, 1.0, 0, 0, 0, 0), "pixdim")
    patched("nan_pixdim.nii", 76, "8f", (1.0, float("nan"), 1.0, 1.0, 0, 0, 0, 0), "pixdim")
    patched("bad_datatype.nii", 70, "hh", (128, 24), "datatype")  # RGB24
    # Make the geometry come from pixdim alone in the pixdim cases.
    for name in ("bad_pixdim.nii", "nan_pixdim.nii"):
        patch_nifti(os.path.join(folder, name), 252, "hh", (0, 0))

    img = nib.Nifti1Image(np.zeros((5, 4, 3, 2), np.int16), np.eye(4))
    nib.save(img, os.path.join(folder, "four_d.nii"))
    case("four_d.nii", "4-D", "nifti")
    img = nib.Nifti1Image(np.array([[[1.0, 40000.0]]], np.float32), np.eye(4))
    nib.save(img, os.path.join(folder, "out_of_range.nii"))
    case("out_of_range.nii", "40000", "nifti")
    pair = nib.Nifti1Pair(hu.astype(np.int16), np.eye(4))
    nib.save(pair, os.path.join(folder, "pair.img"))
    case("pair.hdr", "pair", "nifti")
    shutil.copyfile(os.path.join(folder, "pair.hdr"), os.path.join(folder, "pair_header_named.nii"))
    case("pair_header_named.nii", "pair", "nifti")

    # DICOM
    iop = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    px = [np.full((4, 5), 1024 + 10 * n, np.int32) + np.arange(20).reshape(4, 5) for n in range(8)]

    os.makedirs(os.path.join(folder, "no_images"), exist_ok=True)
    with open(os.path.join(folder, "no_images", "notes.txt"), "w") as f:
        f.write("There are no DICOM images here.\n")
    case("no_images", "no DICOM images", "dicom")

    two = os.path.join(folder, "two_series")
    uid_a = write_series(two, px[:3], ipps=[[0, 0, 2.0 * k] for k in range(3)], iop=iop, pixel_spacing=[1, 1],
                         description="Bone kernel", key="two-a", names=[f"a/A{k}.dcm" for k in range(3)],
                         series_number=2)
    uid_b = write_series(two, px[3:5], ipps=[[0, 0, 1.0 * k] for k in range(2)], iop=iop, pixel_spacing=[1, 1],
                         description="Soft tissue", key="two-b", names=[f"b/B{k}.dcm" for k in range(2)],
                         series_number=3)
    case("two_series", ["series", "--series"], "dicom", series=[
        {"series_uid": uid_a, "description": "Bone kernel", "image_count": 3, "first_value": int(px[0][0, 0]) - 1024},
        {"series_uid": uid_b, "description": "Soft tissue", "image_count": 2, "first_value": int(px[3][0, 0]) - 1024}])

    t = math.radians(12.0)
    tilt_iop = [1.0, 0.0, 0.0, 0.0, ds_val(math.cos(t)), ds_val(math.sin(t))]
    write_series(os.path.join(folder, "gantry_tilt"), px[:4], ipps=[[0, 0, 2.0 * k] for k in range(4)],
                 iop=tilt_iop, pixel_spacing=[1, 1], description="Tilted", key="tilt")
    case("gantry_tilt", "tilt", "dicom", angle_deg=12.0)

    zs = [0.0, 1.5, 3.0, 6.0, 7.5]  # 4.5 is missing
    write_series(os.path.join(folder, "missing_slice"), px[:5], ipps=[[0, 0, z] for z in zs], iop=iop,
                 pixel_spacing=[1, 1], description="Missing slice", key="missing")
    case("missing_slice", "spacing", "dicom")

    write_series(os.path.join(folder, "duplicate_position"), px[:3], ipps=[[0, 0, 0], [0, 0, 1], [0, 0, 1]],
                 iop=iop, pixel_spacing=[1, 1], description="Duplicate", key="dup")
    case("duplicate_position", "duplicate", "dicom")

    mixed = os.path.join(folder, "mixed_orientation")
    sid = write_series(mixed, px[:3], ipps=[[0, 0, k] for k in range(3)], iop=iop, pixel_spacing=[1, 1],
                       description="Mixed orientation", key="mixo")
    write_ct_slice(os.path.join(mixed, "IM0001.dcm"), pixels=px[1], ipp=[0, 0, 1], iop=[1, 0, 0, 0, 0, -1],
                   pixel_spacing=[1, 1], series_uid=sid, study_uid=uid("mixo", "study"),
                   frame_uid=uid("mixo", "frame"), sop_uid=uid("mixo", "sop", 1), instance=2,
                   description="Mixed orientation")
    case("mixed_orientation", "orientation", "dicom")

    mixed = os.path.join(folder, "mixed_size")
    sid = write_series(mixed, px[:3], ipps=[[0, 0, k] for k in range(3)], iop=iop, pixel_spacing=[1, 1],
                       description="Mixed size", key="mixs")
    write_ct_slice(os.path.join(mixed, "IM0002.dcm"), pixels=np.zeros((5, 4), np.int32), ipp=[0, 0, 2],
                   iop=iop, pixel_spacing=[1, 1], series_uid=sid, study_uid=uid("mixs", "study"),
                   frame_uid=uid("mixs", "frame"), sop_uid=uid("mixs", "sop", 2), instance=3,
                   description="Mixed size")
    case("mixed_size", "size", "dicom")

    write_series(os.path.join(folder, "out_of_range"), px[:2], ipps=[[0, 0, k] for k in range(2)], iop=iop,
                 pixel_spacing=[1, 1], description="Too bright", key="range", slope=100.0, intercept=0.0)
    case("out_of_range", "range", "dicom")

    # Truncated files: one slice of a series cut inside its pixel data; a lone file cut in its header.
    trunc = os.path.join(folder, "truncated_series")
    write_series(trunc, px[:4], ipps=[[0, 0, k] for k in range(4)], iop=iop, pixel_spacing=[1, 1],
                 description="Truncated", key="trunc", names=[f"IM{k}.dcm" for k in range(3)] + ["CUT.dcm"])
    cut = os.path.join(trunc, "CUT.dcm")
    data = open(cut, "rb").read()
    open(cut, "wb").write(data[:-17])
    case("truncated_series", ["CUT.dcm", "truncated"], "dicom")
    shutil.copyfile(cut, os.path.join(folder, "truncated_pixels.dcm"))
    case("truncated_pixels.dcm", "truncated", "dicom")
    open(os.path.join(folder, "truncated_header.dcm"), "wb").write(data[:300])
    case("truncated_header.dcm", "truncated", "dicom")

    rgb = pydicom.data.get_testdata_file("SC_rgb_small_odd.dcm")
    shutil.copyfile(rgb, os.path.join(folder, "rgb.dcm"))
    case("rgb.dcm", "RGB", "dicom")
    case("no_such_folder", "no such", "dicom")

    write_json(os.path.join(folder, "expected.json"), {"cases": cases})


# ------------------------------------------------------------------------------------------------


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: make_test_data.py OUTDIR")
    out = os.path.abspath(sys.argv[1])
    src = sample_path()
    if not os.path.isfile(src):
        sys.exit(f"make_test_data: the sample case {src} is missing; run tools/fetch-sample.sh first "
                 "(or point OG_SAMPLE_CASE at a copy of Cranium.inv3)")
    st = os.stat(src)
    h = hashlib.sha256()
    h.update(open(os.path.abspath(__file__), "rb").read())
    h.update(f"{GENERATOR_VERSION}|{src}|{st.st_size}|{st.st_mtime_ns}|{pydicom.__version__}|{nib.__version__}"
             f"|{np.__version__}".encode())
    stamp = h.hexdigest()
    stamp_path = os.path.join(out, ".make_test_data.stamp")
    outputs = ["sample_dicom", "sample_dicom_expected.json", "sample_dicom_expected.raw", "oblique_dicom",
               "oblique_dicom_expected.json", "enhanced_ct.dcm", "ct_small_expected.json", "nifti", "bad",
               "reformat_dicom", "reformat_dicom_expected.json"]
    if os.path.exists(stamp_path) and open(stamp_path).read().strip() == stamp and all(
            os.path.exists(os.path.join(out, o)) for o in outputs):
        print(f"make_test_data: {out} is up to date")
        return
    os.makedirs(out, exist_ok=True)
    if os.path.exists(stamp_path):
        os.remove(stamp_path)
    for o in outputs:  # only what this script writes
        p = os.path.join(out, o)
        if os.path.isdir(p):
            shutil.rmtree(p)
        elif os.path.exists(p):
            os.remove(p)

    matrix, spacing = read_inv3(src)
    sample_geo = make_sample_dicom(out, matrix, spacing)
    make_oblique_dicom(out)
    make_reformat_dicom(out)
    make_ct_small(out)
    make_nifti(out, matrix, sample_geo)
    make_bad(out)
    with open(stamp_path, "w") as f:
        f.write(stamp + "\n")
    print(f"make_test_data: wrote {out}")


if __name__ == "__main__":
    main()
