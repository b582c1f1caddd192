#pragma once
// Virtual osteotomy on a bone label volume: threshold the CT into a bone mask (at CT resolution or
// resampled to a finer isotropic grid), clear the voxels a saw would remove (bounded cutting planes
// and swept cutting curves, each with a kerf), split what is left into 3D connected components
// (segments), and extract each segment's own watertight surface.
//
// Frames and units: every position is in the CT frame (DICOM patient LPS, mm: +x left, +y
// posterior, +z superior; see engine/volume.h), every length in mm, every volume in mm^3. A
// LabelVolume places its voxels in that frame exactly as og::Volume does.
//
// Cut geometry is tested against voxel *centres*: a voxel is removed when its centre lies in the
// cut's kerf region. A cut therefore removes whole voxels. So that a cut always cuts, its slab is
// at least one voxel step thick along its normal (grid_kerf_mm): two face-neighbouring voxels
// differ by at most that step in their distance to the plane, so no pair of them can lie on the two
// sides of the slab and bridge it (split() joins face neighbours). A saw blade thinner than the
// CT's slice spacing (1 mm on 1.5 mm slices) therefore removes 1.5 mm of voxels on that grid; use a
// finer label grid (bone_mask's iso_spacing_mm) where the removed bone's volume matters.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/mesh.h"
#include "engine/progress.h"
#include "engine/volume.h"

namespace og::plan {

/// uint16 labels on a regular grid with og::Volume's geometry convention: voxel (i, j, k) -- i
/// fastest in memory -- sits at p_ct_mm = origin_mm + direction * (spacing_mm .* (i, j, k)) (the
/// voxel centre), direction orthonormal (determinant +-1). Label 0 = no bone; 1..65535 = segments.
struct LabelVolume {
  std::array<int, 3> dims{0, 0, 0};                          ///< nx (i), ny (j), nz (k)
  Eigen::Vector3d spacing_mm{1.0, 1.0, 1.0};                 ///< voxel size along i, j, k (mm)
  Eigen::Vector3d origin_mm{0.0, 0.0, 0.0};                  ///< CT-frame (LPS) centre of voxel (0,0,0)
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();   ///< columns: i, j, k axes in LPS
  std::vector<uint16_t> labels;                              ///< nx*ny*nz labels, i fastest

  size_t voxel_count() const { return size_t(dims[0]) * size_t(dims[1]) * size_t(dims[2]); }
  size_t index(int i, int j, int k) const {
    return (size_t(k) * size_t(dims[1]) + size_t(j)) * size_t(dims[0]) + size_t(i);
  }
  uint16_t at(int i, int j, int k) const { return labels[index(i, j, k)]; }
  bool contains(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < dims[0] && j < dims[1] && k < dims[2];
  }
  /// Volume of one voxel in mm^3.
  double voxel_volume_mm3() const { return spacing_mm.prod(); }
  /// CT-frame (LPS, mm) position of voxel (i, j, k); fractional indices allowed.
  Eigen::Vector3d position_mm(double i, double j, double k) const;
  /// Inverse of position_mm: the fractional voxel index (i, j, k) of a CT-frame point (mm).
  Eigen::Vector3d index_of(const Eigen::Vector3d& p_ct_mm) const;
  /// Number of voxels carrying `label`.
  size_t count(uint16_t label) const;
  /// Throws og::ArgumentError naming the field if dims, spacing, origin, direction or the label
  /// count are invalid.
  void validate() const;
};

/// Largest label grid bone_mask will build (voxels); a finer request throws og::ArgumentError.
inline constexpr size_t kMaxLabelVoxels = 400'000'000;

/// The bone mask of a CT: label 1 where lo_hu <= HU <= hi_hu, else 0.
/// iso_spacing_mm = 0: on the CT's own grid (same dims and geometry).
/// iso_spacing_mm > 0: on an isotropic grid of that spacing with the CT's origin and direction,
/// covering the CT's voxel-centre extent (dims_a = floor((n_a - 1) * spacing_a / iso) + 1), HU
/// interpolated trilinearly at each new voxel centre and then thresholded.
/// Runs over slices on og::parallel_for (`threads` <= 0: all hardware threads).
/// Throws og::ArgumentError on an invalid CT, non-finite or inverted thresholds (lo_hu > hi_hu),
/// a negative or non-finite spacing, or a grid of more than kMaxLabelVoxels voxels.
LabelVolume bone_mask(const Volume& ct, float lo_hu, float hi_hu, double iso_spacing_mm = 0, int threads = 0);

/// The CT value bone_mask thresholds at label voxel (i, j, k): the CT voxel itself when `labels`
/// is on the CT's own grid (same dims and spacing), else the CT's trilinear interpolation at the
/// voxel's centre (the resampled grid shares the CT's origin and direction). The indices must be
/// inside `labels`.
float ct_value_at_label_voxel(const Volume& ct, const LabelVolume& labels, int i, int j, int k);

/// A bounded cutting plane (saw cut) in the CT frame. The plane passes through point_mm with the
/// given normal (any length > 0; normalised on use). Exactly one bound must be set:
///  * radius_mm > 0: the disc of that radius about point_mm in the plane, or
///  * polygon_mm (>= 3 points, CT frame mm): the polygon after projecting its points onto the
///    plane along the normal (even-odd point-in-polygon test; need not be convex, must enclose an
///    area).
/// The cut removes the prism "bound x [-kerf/2, +kerf/2] along the normal" (its footprint is the
/// bound projected along the normal). An unbounded plane is deliberately not offered.
struct PlaneCut {
  Eigen::Vector3d point_mm{0.0, 0.0, 0.0};          ///< a point of the plane (CT frame, mm)
  Eigen::Vector3d normal{0.0, 0.0, 1.0};            ///< plane normal (CT frame, unitless)
  double radius_mm = 0;                             ///< disc bound about point_mm (0 = not set)
  std::vector<Eigen::Vector3d> polygon_mm;          ///< polygon bound (empty = not set)
  double kerf_mm = 1.0;                             ///< saw-blade width (mm), > 0
};

/// The slab thickness a cut of `kerf_mm` with unit `normal` removes on the grid of `labels`:
/// max(kerf_mm, the largest |normal . axis_a| spacing_a), the most that the distance to the plane
/// changes between two face-neighbouring voxels (see the header comment).
double grid_kerf_mm(const LabelVolume& labels, const Eigen::Vector3d& normal, double kerf_mm);

/// Clears (sets to 0) every voxel whose centre lies within grid_kerf_mm / 2 of the plane
/// (|n . (c - p)| <= grid_kerf_mm / 2) and whose projection onto the plane lies inside the bound. Only the voxels in the cut
/// region's bounding box are visited, in parallel over slices.
/// Throws og::ArgumentError on an invalid cut (see PlaneCut: no bound or both bounds, a degenerate
/// polygon, a zero or non-finite normal, kerf <= 0, non-finite values) or label volume.
void apply_cut(LabelVolume& labels, const PlaneCut& cut, int threads = 0);

/// A cutting curve: a polyline picked on the surface (CT frame, mm; open, or closed with a last
/// segment back to the first point), swept along `direction` (normalised on use; e.g. the view
/// direction into the bone) from each point to depth_mm. The swept surface is the union of the
/// parallelograms {a + s (b - a) + t depth direction : s, t in [0, 1]} over the polyline's segments
/// (a, b). The cut removes every voxel whose centre lies within kerf/2 of that surface.
struct CurveCut {
  std::vector<Eigen::Vector3d> points_mm;           ///< >= 2 polyline points (CT frame, mm)
  bool closed = false;                              ///< joins the last point back to the first
  Eigen::Vector3d direction{0.0, 0.0, -1.0};        ///< sweep direction (CT frame, unitless)
  double depth_mm = 0;                              ///< sweep length (mm), > 0
  double kerf_mm = 1.0;                             ///< saw-blade width (mm), > 0
};

/// Clears every voxel whose centre lies within kerf/2 of the curve's swept surface (within
/// grid_kerf_mm / 2 of each parallelogram, with that parallelogram's normal). Only the
/// voxels in each parallelogram's bounding box are visited, in parallel over slices.
/// Throws og::ArgumentError on < 2 points, non-finite values, a zero direction, depth_mm <= 0 or
/// kerf_mm <= 0, or an invalid label volume.
void apply_cut(LabelVolume& labels, const CurveCut& cut, int threads = 0);

/// One piece of bone after a split.
struct Segment {
  uint16_t label = 0;            ///< its label in the volume (for a fragment: see SplitReport)
  size_t voxels = 0;             ///< voxel count
  double volume_mm3 = 0;         ///< voxels * voxel volume (mm^3)
  Eigen::Vector3d centroid_mm{0.0, 0.0, 0.0};  ///< mean voxel centre, CT frame (mm)
};

/// What split() does with components smaller than its threshold.
enum class FragmentPolicy {
  MergeIntoLargestNeighbour,  ///< give the fragment the label of the segment it faces most (else drop)
  Drop,                       ///< clear the fragment's voxels (label 0)
};

/// The result of split().
struct SplitReport {
  /// The segments, labels 1..n, in decreasing voxel count (ties: the one whose first voxel in
  /// memory order comes first); counts, volumes and centroids include the fragments merged into them.
  std::vector<Segment> segments;
  /// The small components found, with their own voxels, volume and centroid, in decreasing voxel
  /// count (ties: first voxel in memory order); `label` is the segment each was merged into, or 0
  /// if it was dropped.
  std::vector<Segment> fragments;
  FragmentPolicy policy = FragmentPolicy::MergeIntoLargestNeighbour;  ///< the policy split() applied
};

/// Splits the bone into segments: the 3D connected components of all non-zero voxels, whatever
/// their current labels, with **6-connectivity** (voxels are connected through shared faces only;
/// so a cut of one voxel layer separates, and bone touching along an edge or corner does not join).
/// Components with volume_mm3 < min_fragment_mm3 are fragments: with MergeIntoLargestNeighbour each
/// takes the label of the segment (non-fragment component) it faces most -- counted over the
/// fragment's voxel faces, walking from each along the grid axis across at most contact_gap_mm of
/// empty (label 0) voxels, such as a kerf, to the first bone voxel -- and is dropped (and reported
/// with label 0) when no segment is within reach; with Drop each is cleared. Ties go to the larger
/// segment. Every other component becomes a segment, relabelled 1..n by decreasing size.
/// The result is deterministic (independent of `threads`). Runs in time linear in the voxel count
/// (scanline runs joined with union-find).
/// Throws og::ArgumentError on an invalid label volume, a negative or non-finite threshold or gap,
/// or more than 65535 segments (raise min_fragment_mm3).
SplitReport split(LabelVolume& labels, double min_fragment_mm3, FragmentPolicy policy,
                  double contact_gap_mm = 2.0, int threads = 0);

/// The watertight, outward-facing surface (CT frame, mm; triangles counter-clockwise from
/// outside) of the voxels carrying `label`: marching cubes at 0 over a binary int16 volume
/// (+100 inside, -100 outside) of the label's bounding box plus a one-voxel margin, closed at the
/// grid border (pad_border). Vertices lie half-way between voxel centres, so the surface encloses
/// the label's voxels (its volume matches theirs to within the chamfered edges, less than one voxel
/// layer). Cut faces are closed because kerf voxels are 0. smooth_iterations > 0 applies that many
/// Taubin passes (og::smooth_taubin; shrink-free, keeps the topology); 0 (default) leaves the
/// marching-cubes surface as is. threads <= 0: all hardware threads. `progress` (optional) is passed
/// to the extraction: its fraction goes 0 -> 1, and setting its cancel flag stops with og::Cancelled.
/// Throws og::ArgumentError on an invalid label volume, label 0, a label no voxel carries, or
/// smooth_iterations < 0.
Mesh segment_surface(const LabelVolume& labels, uint16_t label, int threads = 0, int smooth_iterations = 0,
                     Progress* progress = nullptr);

/// The label at a CT-frame point (mm): the label of the voxel whose centre is nearest, or, if that
/// is 0 (a landmark picked on the surface lies between voxels) or outside the grid, the most common
/// non-zero label among the voxel centres within search_radius_mm of the point (ties: the label
/// with the voxel nearest the point, then the smaller label). 0 if there is none.
/// Throws og::ArgumentError on a non-finite point or a negative or non-finite radius.
uint16_t label_at(const LabelVolume& labels, const Eigen::Vector3d& p_mm, double search_radius_mm = 2.0);

}  // namespace og::plan
