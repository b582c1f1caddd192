#!/usr/bin/env bash
# Runs the CLI on hand-made bad files and prints the rows of the table in docs/bad-input.md
# (format | bad input | exit code | message).   tests/fuzz/bad_inputs.sh path/to/orthoguide
set -u
og=$(realpath "$1")
d=$(mktemp -d /tmp/og-bad.XXXXXX)
cd "$d"
row() {  # format, what, command...
  local fmt=$1 what=$2
  shift 2
  local msg rc
  timeout 60 "$@" >/dev/null 2>err.txt
  rc=$?
  msg=$(grep -v '^\s*$' err.txt | tail -1)
  msg=${msg//$d\//}
  printf '| %s | %s | %s | `%s` |\n' "$fmt" "$what" "$rc" "${msg//|/\\|}"
}
good_csv=$'name,x,y,z\nF1,0,0,0\nF2,10,0,0\nF3,0,10,0\nF4,0,0,10\n'
printf '%s' "$good_csv" > trk.csv
# NIfTI
printf 'not a nifti file at all' > short.nii
python3 - <<'PY'
import struct
h=bytearray(352); struct.pack_into('<i',h,0,348); struct.pack_into('<8h',h,40,3,32767,32767,32767,1,1,1,1)
struct.pack_into('<hh',h,70,4,16); struct.pack_into('<8f',h,76,1,1,1,1,1,1,1,1); struct.pack_into('<f',h,108,352); h[344:348]=b'n+1\0'
open('huge_dims.nii','wb').write(h)
h2=bytearray(h); struct.pack_into('<8h',h2,40,3,-2,2,2,1,1,1,1); open('negative_dim.nii','wb').write(h2)
h3=bytearray(h); struct.pack_into('<8h',h3,40,3,2,2,2,1,1,1,1); struct.pack_into('<8f',h3,76,1,float('nan'),1,1,1,1,1,1); open('nan_spacing.nii','wb').write(bytes(h3)+b'\0'*16)
h4=bytearray(h); struct.pack_into('<8h',h4,40,3,2,2,2,1,1,1,1); struct.pack_into('<hh',h4,70,1536,128); open('dtype_float128.nii','wb').write(bytes(h4)+b'\0'*128)
h5=bytearray(h); struct.pack_into('<8h',h5,40,3,2,2,2,1,1,1,1); open('truncated_voxels.nii','wb').write(bytes(h5)+b'\0'*3)
open('tiny.nii','wb').write(bytes(h5)+b'\0'*16)
PY
for f in short huge_dims negative_dim nan_spacing dtype_float128 truncated_voxels; do row NIfTI "$f.nii" "$og" info "$f.nii"; done
# InVesalius
printf 'garbage' > garbage.inv3
row ".inv3" "not a tar.gz" "$og" info garbage.inv3
# plan script
printf 'load sample\nthreshold abc 3071\n' > bad_number.ogplan
printf 'load sample\nfly-to-moon 1 2 3\n' > unknown.ogplan
printf 'landmark N 1 2\n' > few_args.ogplan
printf 'landmark N 1 2 nan\n' > nan.ogplan
for f in bad_number unknown few_args nan; do row "plan script" "$f.ogplan" "$og" plan run "$f.ogplan" --out out-$f --no-surfaces; done
# fiducial CSV
printf 'F1,1,2\n' > three_fields.csv
printf 'F1,1,2,abc\nF2,1,1,1\nF3,2,2,2\n' > not_number.csv
printf 'F1,1,2,3\nF1,1,2,3\nF3,2,2,2\n' > twice.csv
printf '# nothing\n' > empty.csv
printf 'F1,1,2,1e999\n' > overflow.csv
for f in three_fields not_number twice empty overflow; do row "fiducial CSV" "$f.csv" "$og" register --ct "$f.csv" --tracker trk.csv; done
# registration body
printf '{"format":"orthoguide-registration-body","version":99}' > v99.json
printf '{"format":"orthoguide-registration-body","version":1,"marker_tool":"b","probe_tool":"p","tip_probe_mm":[0,0],"fiducials":[]}' > tip2.json
printf '{"format":' > cut.json
for f in v99 tip2 cut; do row "registration body" "$f.json" "$og" register --ct trk.csv --body "$f.json"; done
# recording
printf '{"format":"orthoguide-tracker-recording","version":1,"source":"x"}\n{"tool":"p","T":[1,2],"status":"ok"}\n{}\n' > short_T.jsonl
printf 'hello\n' > no_header.jsonl
printf '{"format":"orthoguide-tracker-recording","version":1,"source":"x"}\n{"tool":"p","T":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1],"status":"exploded","device_frame":1,"device_time_s":0,"host_time_ns":1,"rms_mm":0}\n{}\n' > bad_status.jsonl
for f in short_T no_header bad_status; do row recording "$f.jsonl" "$og" pivot --recording "$f.jsonl" --tool p; done
row recording "replay of no_header.jsonl" "$og" track --source replay:no_header.jsonl --frames 1
# scenario
printf '{"version":1,"bogus":true}' > unknown_key.json
printf '[1,2,3]' > array.json
printf '{"version":' > cut_scn.json
for f in unknown_key array cut_scn; do row scenario "$f.json" "$og" tracker-sim --scenario "$f.json" --igtl 0 --seconds 0.1; done
# navigation plan
printf '{"format":"orthoguide-case"}' > wrong_format.json
printf '{"format":"orthoguide-navigation-plan","schema_version":1,"units":"inch"}' > inch.json
printf '%s' "$good_csv" > reg.csv
for f in wrong_format inch cut; do row "navigation plan" "$f.json" "$og" guide --plan "$f.json" --registration v99.json --source replay:short_T.jsonl --head h --maxilla m --frames 1; done
# photo / EXIF
printf '\xff\xd8\xff\xe1\x00\x10Exif\x00\x00MM\x00\x2a\x00\x00\x00\x08' > exif_cut.jpg
printf 'GIF89a' > not_photo.jpg
for f in exif_cut not_photo; do row "photo (EXIF)" "$f.jpg" "$og" nhp solve --photo "$f.jpg" --volume short.nii; done
# DICOM (the structure walk refuses these before GDCM allocates what their lengths claim)
python3 - <<'PY'
import struct
def el(g, e, vr, val):
    if len(val) % 2: val += b'\0'
    return struct.pack('<HH', g, e) + vr + struct.pack('<H', len(val)) + val
def part10(ts, ds):
    meta = el(2, 0x10, b'UI', ts)
    return b'\0' * 128 + b'DICM' + struct.pack('<HH', 2, 0) + b'UL' + struct.pack('<HI', 4, len(meta)) + meta + ds
sop = el(8, 0x16, b'UI', b'1.2.840.10008.5.1.4.1.1.2')
open('not_dicom.dcm', 'wb').write(b'hello')
open('five_bytes.dcm', 'wb').write(bytes([8, 0, 0, 0, 0]))  # once aborted the process inside GDCM
open('stray_delimiter.dcm', 'wb').write(part10(b'1.2.840.10008.1.2.1', sop + bytes([0xfe, 0xff, 0xdd, 0xe0, 0, 0, 0, 0]) + el(8, 0x60, b'CS', b'CT')))
open('huge_length.dcm', 'wb').write(part10(b'1.2.840.10008.1.2.1', sop + bytes([8, 0x79, 0x1a, 0xd6, 0x0c, 0xb9, 0x6d, 0xae]) + b'\0' * 64))
open('cut_meta.dcm', 'wb').write(part10(b'1.2.840.10008.1.2.1', b'')[:150])
px = struct.pack('<HH', 0x7fe0, 0x10) + b'OW' + struct.pack('<HI', 0, 800) + b'\0' * 100
open('cut_pixels.dcm', 'wb').write(part10(b'1.2.840.10008.1.2.1', sop + el(0x28, 0x10, b'US', struct.pack('<H', 20)) + el(0x28, 0x11, b'US', struct.pack('<H', 20)) + px))
PY
for f in not_dicom five_bytes huge_length stray_delimiter cut_meta cut_pixels; do row DICOM "$f.dcm" "$og" info "$f.dcm"; done
# camera (orthoguide nhp calibrate --out)
printf '{"width_px": 4000, "height_px": 3000, "f_px": 3200, "cx_px": 2000, "cy_px": 1500}' > cam_no_dist.json
printf '{"width_px": 4000, "height_px": 3000, "f_px": -1, "cx_px": 2000, "cy_px": 1500, "distortion": [0,0,0,0,0]}' > cam_neg_f.json
printf '{"width_px": 4000.5}' > cam_float_w.json
convert -size 40x30 xc:gray grey.png  # imagemagick (install-deps.sh)
for f in cam_no_dist cam_neg_f cam_float_w; do row camera "$f.json" "$og" nhp solve --photo grey.png --volume tiny.nii --camera "$f.json"; done
# pivot tip (orthoguide pivot --out)
printf '{"format":"orthoguide-pivot","version":1,"tool":"p","tip_probe_mm":[1,2]}' > tip2d.json
printf '{"format":7,"version":1,"tool":"p","tip_probe_mm":[1,2,3]}' > tip_format.json
for f in tip2d tip_format; do row "pivot tip" "$f.json" "$og" regbody --marker m --probe p --tip "$f.json" --point A=short_T.jsonl --out body.json; done
rm -rf "$d"
