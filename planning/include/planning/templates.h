#pragma once
// Osteotomy templates: the usual orthognathic cuts placed from landmarks. A template is not a cut
// of its own: it EXPANDS into ordinary plan operations (OpCutPlane / OpCutCurve) that the user can
// read, copy into the script and edit like any other cut. The `template` script command
// (plan_script.h, docs/plan-script.md) expands with the landmarks present when it is replayed.
//
// Frames and units: landmarks and results are in the CT frame (DICOM patient LPS, mm: +x patient
// left, +y posterior, +z superior); lengths in mm. Expanded coordinates are rounded to 0.01 mm and
// normals / directions to 1e-5, so the text the replay reports is short and, copied back into a
// script, gives exactly the same cuts.
//
// These are geometric approximations for planning, not anatomy: each one is derived from a few
// landmarks and a handful of fixed margins (documented per template below), so check each cut on the
// surface and edit it where the patient differs. Every function throws og::ArgumentError naming the
// missing landmarks, e.g. "lefort1 template needs landmarks U1, U6-L, U6-R (missing: U6-L)".
#include <string>
#include <vector>

#include "planning/landmarks.h"
#include "planning/plan_script.h"

namespace og::plan {

/// Le Fort I. Needs U1, U6-L and U6-R; their plane is the occlusal plane, with normal n (pointing
/// superior), anterior axis a (from the U6 midpoint M towards U1, in the plane) and lateral axis l
/// (towards U6-L). Expands into two bounded cut planes:
///  * `lefort1-horizontal`: parallel to the occlusal plane, height_above_occlusal_mm above it
///    (along n), bounded in the (a, l) frame by a stepped polygon: from kLeFortStep_mm behind M
///    to kLeFortAnterior_mm in front of U1 it reaches kLeFortLateralAnterior_mm beyond the outermost
///    U6 (through the lateral walls and zygomatic buttresses); behind that, back to
///    kLeFortPosterior_mm behind M, only kLeFortLateralPosterior_mm beyond them, which keeps the
///    cut medial to the coronoid processes and the rami;
///  * `lefort1-pterygomaxillary`: the pterygomaxillary separation behind the tuberosities, the plane
///    perpendicular to a (coronal to the occlusal plane) kLeFortPosterior_mm behind M, as wide as the
///    narrow part, from kLeFortBelow_mm below the occlusal plane up to 1 mm above the horizontal
///    cut, so the two cuts meet along the posterior edge of the horizontal one.
/// On the sample CT (assets/plans/lefort1_sample.ogplan) this reproduces the hand-placed cuts of
/// that script to within a few millimetres (the horizontal plane follows the occlusal plane's tilt).
/// Throws og::ArgumentError on missing landmarks, coincident or collinear U1 / U6s, a non-positive or
/// non-finite height or kerf.
inline constexpr double kLeFortPosterior_mm = 37.5;        ///< behind the U6 midpoint (past the tuberosities)
inline constexpr double kLeFortAnterior_mm = 15;           ///< in front of U1
inline constexpr double kLeFortStep_mm = 5.5;              ///< where the wide part begins, behind M
inline constexpr double kLeFortLateralAnterior_mm = 36;    ///< beyond the U6s, in front of the step
inline constexpr double kLeFortLateralPosterior_mm = 13;   ///< beyond the U6s, behind the step
inline constexpr double kLeFortBelow_mm = 5;               ///< pterygomaxillary cut below the occlusal plane
std::vector<Op> lefort1_template(const LandmarkSet& landmarks, double height_above_occlusal_mm = 27,
                                 double kerf_mm = 1.0);

/// Mandible separation between the teeth (for a model where the teeth are in occlusion and the
/// threshold joins upper and lower rows). Needs U1 and L1; uses U6-L/L6-L and U6-R/L6-R where
/// present. The plane passes through the incisor midpoint I = (U1 + L1) / 2 and, per side, the
/// molar midpoint (U6 + L6) / 2 (or the one molar landmark of that side present):
///  * molars on both sides: the plane through I and the two molar points;
///  * on one side: the plane through I and that molar point, as close to axial (CT z) as possible;
///  * none: the axial plane through I.
/// One cut plane, `mandible-separation`, bounded by a rectangle in the plane: kSeparationAnterior_mm
/// in front of I, kSeparationPosterior_mm behind the rearmost molar point (kSeparationNoMolar_mm
/// behind I without molars), laterally kSeparationLateral_mm beyond the molar points (symmetric about
/// I when one side is missing; +-kSeparationNoMolarHalfWidth_mm without molars). It stops in front of
/// the rami: the condyles (and coronoids) need their own cuts. Throws og::ArgumentError on missing
/// U1 / L1 or a non-positive kerf.
inline constexpr double kSeparationAnterior_mm = 10;
inline constexpr double kSeparationPosterior_mm = 12;
inline constexpr double kSeparationLateral_mm = 6;
inline constexpr double kSeparationNoMolar_mm = 45;
inline constexpr double kSeparationNoMolarHalfWidth_mm = 30;
std::vector<Op> mandible_separation_template(const LandmarkSet& landmarks, double kerf_mm = 1.0);

/// Bilateral sagittal split osteotomy, one side ('L' or 'R', patient left / right). Needs Go-<side>
/// and L6-<side>; uses B (midline) where present. Approximation, in CT axes (the head roughly
/// aligned with the scanner, as in the sample): anterior a = the direction from Go to L6 along CT y,
/// lateral e = +x for L, -x for R. One cutting curve, `sagittal-split-<side>`, on the buccal side,
/// kSagittalLateralOffset_mm lateral to the more lateral of L6 / Go, through
///  * P0 = L6 - 25 a + 8 z: behind the last molar, on the anterior border of the ramus,
///  * P1 = L6 - 12 a - 6 z: down the external oblique ridge, below the alveolar crest, behind the
///    second molar,
///  * P2 = P1 straight down to the lower border: to Go.z - 8 mm, or lower where Me (Me.z - 3) or B
///    (B.z - 20) say the border is lower,
/// swept medially (-e) by kSagittalLateralOffset_mm + depth_mm. In the voxel model a cut separates
/// only where it crosses the whole bone: the surgeon's split along the medullary bone is not
/// modelled, so the buccal-to-lingual cut at P1-P2 is what parts the distal (tooth-bearing) segment
/// from the proximal (ramus, angle, condyle) one; raise depth_mm for a thick body. Throws
/// og::ArgumentError on missing landmarks, a side other than 'L' / 'R', L6 not in front of Go, L6
/// on the wrong side of B, or a non-positive depth or kerf.
inline constexpr double kSagittalLateralOffset_mm = 3;
std::vector<Op> sagittal_split_template(const LandmarkSet& landmarks, char side, double kerf_mm = 1.0,
                                        double depth_mm = 8);

/// The template of an OpTemplate with its parameters (unset ones take the defaults above).
std::vector<Op> expand_template(const OpTemplate& t, const LandmarkSet& landmarks);

}  // namespace og::plan
