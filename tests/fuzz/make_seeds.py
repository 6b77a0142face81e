#!/usr/bin/env python3
# Writes the seed corpora of the fuzz targets (tests/fuzz/corpus/<target>/seed-*): small valid files of each format,
# each exercising a different path of its reader. Run from anywhere; it writes next to itself. Inputs that once
# crashed a target (crash-*) or that guard a fix (regression-*) are kept beside the seeds and are not touched here.
import gzip, io, json, os, struct, tarfile, zlib

here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")

def put(target, name, data):
    os.makedirs(os.path.join(here, target), exist_ok=True)
    with open(os.path.join(here, target, "seed-" + name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

voxels8 = bytes((i * 7) % 256 for i in range(4 * 3 * 2))
voxels16 = struct.pack("<24h", *[(i * 37) % 500 - 100 for i in range(24)])
voxelsf = struct.pack("<24f", *[i * 0.5 for i in range(24)])

# --- NRRD: attached raw (big endian, LPS directions), gzip, detached raw (data.raw beside the input), 2D.
put("nrrd", "raw-be", b"NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: big\nencoding: raw\n"
    b"space: left-posterior-superior\nspace directions: (1,0,0) (0,1.5,0) (0,0,2)\nspace origin: (1,2,3)\n\n"
    + struct.pack(">24h", *[(i * 37) % 500 - 100 for i in range(24)]))
put("nrrd", "gzip", b"NRRD0005\ntype: float\ndimension: 3\nsizes: 4 3 2\nspacings: 1 1 1\nendian: little\nencoding: gzip\n"
    b"volscope_rescale_slope:=2\n\n" + gzip.compress(voxelsf))
put("nrrd", "detached", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 16 16 16\nencoding: raw\n"
    "byte skip: 0\ndata file: data.raw\n")
put("nrrd", "2d", b"NRRD0004\ntype: int\ndimension: 2\nsizes: 4 6\nendian: little\nencoding: raw\n\n"
    + struct.pack("<24i", *range(24)))

# --- MetaImage: local with a transform, detached, zlib-compressed.
put("metaimage", "local", b"ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n"
    b"ElementSpacing = 0.5 0.75 2\nOffset = 10 -20 30\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\n"
    b"BinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n" + voxels16)
put("metaimage", "detached", "ObjectType = Image\nNDims = 3\nDimSize = 16 16 16\nElementType = MET_UCHAR\n"
    "HeaderSize = 0\nElementDataFile = data.raw\n")
put("metaimage", "compressed", b"NDims = 3\nDimSize = 4 3 2\nElementType = MET_DOUBLE\nCompressedData = True\n"
    b"ElementDataFile = LOCAL\n" + zlib.compress(struct.pack("<24d", *[i * 0.25 for i in range(24)])))

# --- NIfTI-1: sform with scaling (int16), qform (float32).
def nifti(datatype, bitpix, data, qform):
    hdr = bytearray(348)
    struct.pack_into("<i", hdr, 0, 348)
    struct.pack_into("<8h", hdr, 40, 3, 4, 3, 2, 1, 1, 1, 1)
    struct.pack_into("<hh", hdr, 70, datatype, bitpix)
    struct.pack_into("<8f", hdr, 76, -1 if qform else 1, 0.5, 0.75, 2, 1, 1, 1, 1)
    struct.pack_into("<f", hdr, 108, 352)
    struct.pack_into("<ff", hdr, 112, 2.0, -100.0)
    hdr[123] = 2
    if qform:
        struct.pack_into("<hh", hdr, 252, 1, 0)
        struct.pack_into("<6f", hdr, 256, 0.0, 0.0, 0.7071068, 1.0, 2.0, 3.0)
    else:
        struct.pack_into("<hh", hdr, 252, 0, 1)
        struct.pack_into("<4f", hdr, 280, -0.5, 0, 0, 12)
        struct.pack_into("<4f", hdr, 296, 0, 0.75, 0, -8)
        struct.pack_into("<4f", hdr, 312, 0, 0, 2, 4)
    hdr[344:348] = b"n+1\0"
    return bytes(hdr) + b"\0\0\0\0" + data
put("nifti", "sform-int16", nifti(4, 16, voxels16, False))
put("nifti", "qform-float", nifti(16, 32, voxelsf, True))

# --- InVesalius: a gzipped tar with main.plist and matrix.dat.
def inv3(dtype, data, plist_first=True):
    plist = ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<plist version=\"1.0\"><dict>"
             "<key>modality</key><string>CT</string><key>name</key><string>fuzz</string>"
             "<key>spacing</key><array><real>0.5</real><real>0.5</real><real>1.5</real></array>"
             "<key>matrix</key><dict><key>dtype</key><string>%s</string><key>filename</key>"
             "<string>matrix.dat</string><key>shape</key><array><integer>2</integer><integer>3</integer>"
             "<integer>4</integer></array></dict></dict></plist>\n" % dtype).encode()
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode="w:gz", format=tarfile.USTAR_FORMAT) as t:
        entries = [("main.plist", plist), ("matrix.dat", data)]
        for name, content in (entries if plist_first else entries[::-1]):
            info = tarfile.TarInfo(name)
            info.size = len(content)
            info.mtime = 0
            t.addfile(info, io.BytesIO(content))
    return out.getvalue()
put("inv3", "int16", inv3("int16", voxels16))
put("inv3", "matrix-first", inv3("&lt;f4", voxelsf, plist_first=False))

# --- DICOM: a CT slice in explicit VR little endian, written element by element.
def element(group, elem, vr, value):
    if isinstance(value, str):
        value = value.encode()
        if len(value) % 2:
            value += b"\0" if vr == "UI" else b" "
    if vr in ("OB", "OW", "SQ", "UN", "UT"):
        return struct.pack("<HH2sHI", group, elem, vr.encode(), 0, len(value)) + value
    return struct.pack("<HH2sH", group, elem, vr.encode(), len(value)) + value
def dicom(z, rows=4, cols=3):
    body = b"".join([
        element(0x0008, 0x0016, "UI", "1.2.840.10008.5.1.4.1.1.2"),
        element(0x0008, 0x0018, "UI", "1.2.826.0.1.3680043.9.9999.2.%d" % z),
        element(0x0008, 0x0060, "CS", "CT"),
        element(0x0020, 0x000d, "UI", "1.2.826.0.1.3680043.9.9999.3"),
        element(0x0020, 0x000e, "UI", "1.2.826.0.1.3680043.9.9999.4"),
        element(0x0020, 0x0013, "IS", str(z + 1)),
        element(0x0020, 0x0032, "DS", "0\\0\\%d" % (2 * z)),
        element(0x0020, 0x0037, "DS", "1\\0\\0\\0\\1\\0"),
        element(0x0028, 0x0002, "US", struct.pack("<H", 1)),
        element(0x0028, 0x0004, "CS", "MONOCHROME2"),
        element(0x0028, 0x0010, "US", struct.pack("<H", rows)),
        element(0x0028, 0x0011, "US", struct.pack("<H", cols)),
        element(0x0028, 0x0030, "DS", "0.5\\0.75"),
        element(0x0028, 0x0100, "US", struct.pack("<H", 16)),
        element(0x0028, 0x0101, "US", struct.pack("<H", 12)),
        element(0x0028, 0x0102, "US", struct.pack("<H", 11)),
        element(0x0028, 0x0103, "US", struct.pack("<H", 1)),
        element(0x0028, 0x1052, "DS", "-1024"),
        element(0x0028, 0x1053, "DS", "1"),
        element(0x7fe0, 0x0010, "OW", struct.pack("<%dh" % (rows * cols), *range(rows * cols))),
    ])
    meta = b"".join([
        element(0x0002, 0x0001, "OB", b"\0\1"),
        element(0x0002, 0x0002, "UI", "1.2.840.10008.5.1.4.1.1.2"),
        element(0x0002, 0x0003, "UI", "1.2.826.0.1.3680043.9.9999.2.%d" % z),
        element(0x0002, 0x0010, "UI", "1.2.840.10008.1.2.1"),
    ])
    group_length = element(0x0002, 0x0000, "UL", struct.pack("<I", len(meta)))
    return b"\0" * 128 + b"DICM" + group_length + meta + body
put("dicom", "ct-slice", dicom(0))

# --- Presets: the bundled ct-bone, a gradient-opacity one and a 2D (widget) one.
tf_dir = os.path.join(os.path.dirname(here), "..", "..", "tf_presets")
with open(os.path.join(tf_dir, "ct-bone.json"), "rb") as f:
    put("preset", "ct-bone", f.read())
put("preset", "gradient", json.dumps({"name": "g", "color": [[0, 0, 0, 0], [100, 1, 1, 1]],
    "opacity": [[0, 0], [100, 0.5]], "gradientOpacity": [[0, 0], [50, 1]], "unitDistance": 2}))
put("preset", "widgets", json.dumps({"name": "w", "widgets": [
    {"shape": "triangle", "center": 300, "width": 100, "height": 500, "shear": 10, "color": [1, 0.5, 0], "opacity": 0.8},
    {"shape": "gaussian", "center": 0, "width": 50, "height": 50, "gradientCenter": 20},
    {"shape": "rectangle", "center": 1000, "width": 200, "height": 800, "gradientMin": 10}],
    "shading": {"enabled": False}}))

# --- Sessions.
put("session", "full", json.dumps({"volume": "head.nrrd", "renderer": "reference",
    "transferFunction": {"color": [[0, 0, 0, 0], [1, 1, 1, 1]], "opacity": [[0, 0], [1, 1]]},
    "camera": {"target": [0, 0, 0], "front": [0, -1, 0], "up": [0, 0, 1], "azimuth": 30, "elevation": 10,
               "roll": 0, "distance": 500, "zoom": 1.5, "projection": "perspective", "fieldOfView": 30,
               "orthoHeight": 300},
    "lights": [{"direction": [0, 0, 1], "color": [1, 1, 1], "headlight": True}], "background": [0.1, 0.2, 0.3],
    "render": {"width": 64, "height": 48, "mode": "mip", "step": 0.25, "earlyTermination": True,
               "terminationAlpha": 0.95}}))
put("session", "minimal", json.dumps({"volume": "v.nrrd"}))
