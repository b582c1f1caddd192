#pragma once
// Parts of a thresholded CT that are not the patient's bone: the head holder, the table, a
// positioning aid. They reach the bone threshold (a head holder's plastic or carbon fibre, 300 to
// 800 HU on the sample) but are no anatomy: left in, each becomes a coloured "segment" that the
// split, the collision check and every export would carry.
//
// The rule (find_holder_parts), applied to each 6-connected part of the bone mask:
//  1. it is not the largest part (the skull is);
//  2. it holds at least min_volume_mm3 (1 cm^3; smaller pieces are the split's fragments);
//  3. it reaches the edge of the scan (a voxel on the grid's border): supports and tables run on
//     past the reconstructed field of view, the head does not;
//  4. its densest 1 % of voxels stay under max_hu (1000 HU): every bone part of a centimetre and
//     more carries cortical bone or tooth, 1000 HU and over in an adult CT (cortical bone about
//     1000-1900 HU, enamel about 2000-3000 HU), while the plastics and carbon fibre of holders and
//     tables lie far below.
// A part the rule misses (a holder touching the head, a denser aid) is removed by a point on it
// (remove_part_at). Positions: CT frame (LPS, mm); volumes mm^3; values HU.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "engine/volume.h"
#include "planning/osteotomy.h"

namespace og::plan {

struct HolderRule {
  double min_volume_mm3 = 1000.0;  ///< smallest part taken for a holder
  float max_hu = 1000.0f;          ///< the densest fraction of a holder's voxels stays under this
  double densest_fraction = 0.01;  ///< that fraction (0.01: the 99th percentile)
};

/// One part of the bone mask and the figures the rule judged it by.
struct BonePart {
  size_t voxels = 0;
  double volume_mm3 = 0;
  Eigen::Vector3d centroid_mm{0, 0, 0};
  Eigen::AlignedBox3d box_mm;   ///< bounding box of its voxel centres (CT frame)
  float dense_hu = 0;           ///< the HU its densest fraction reaches (the 99th percentile)
  float max_hu = 0;
  bool at_scan_edge = false;
  bool largest = false;
};

/// The parts of `bone` (non-zero voxels, 6-connected) that the rule takes for a holder, largest
/// first. `ct` gives the values (on the label grid as bone_mask sampled them:
/// ct_value_at_label_voxel). Throws og::ArgumentError on an invalid label volume or CT, or a rule
/// with a negative volume, a non-finite value or a fraction outside (0, 1).
std::vector<BonePart> find_holder_parts(const LabelVolume& bone, const Volume& ct, const HolderRule& rule = {},
                                        int threads = 0);

/// Clears the voxels of every part find_holder_parts finds; returns those parts.
std::vector<BonePart> remove_holder_parts(LabelVolume& bone, const Volume& ct, const HolderRule& rule = {},
                                          int threads = 0);

/// Clears the part holding the voxel nearest p_ct_mm (label_at's search), and returns it.
/// Throws og::ArgumentError when no bone is within 2 mm of the point, or when the part there is the
/// largest one (the skull: never a holder).
BonePart remove_part_at(LabelVolume& bone, const Volume& ct, const Eigen::Vector3d& p_ct_mm, int threads = 0);

/// "densest 1% under 1000 HU": the rule's value test in words (its figures, not copies of them).
std::string describe_value_test(const HolderRule& rule = {});

/// "29.5 cm3 at (39.0, -40.2, 64.1) mm, densest 1% 556 HU, at the scan's edge": a part in words.
std::string describe(const BonePart& part);

}  // namespace og::plan
