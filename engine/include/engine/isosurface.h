#pragma once
// Iso-surface extraction from a volume (marching cubes with a case table built from a fixed
// face-ambiguity rule, so neighbouring cells always agree and the surface has no cracks).
//
// The surface separates voxels with value >= iso ("inside", e.g. bone) from the rest. Vertices lie
// on grid edges (linear interpolation, kept at least 0.001 voxel from the grid points so no two
// vertices share a position), are shared by every triangle that uses them (one vertex per
// intersected edge: the mesh is indexed and welded), triangles face outward (towards lower values),
// and normals are the negated, normalised value gradient (central differences, spacing-aware).
// Positions are in the CT frame (LPS, mm) through Volume::T_ct_ijk().
#include <memory>

#include "engine/mesh.h"
#include "engine/progress.h"
#include "engine/volume.h"

namespace og {

struct IsoSurfaceOptions {
  float iso = 226.0f;           ///< threshold in the volume's units (HU for CT)
  /// Treat everything outside the volume as below iso, so bone cut by the volume border is closed
  /// with a flat cap half a voxel beyond the last voxel centre: the surface is then watertight.
  bool pad_border = true;
  bool compute_normals = true;
  int threads = 0;              ///< <= 0: all hardware threads
  Progress* progress = nullptr; ///< optional; fraction goes 0 -> 1, cancel stops with og::Cancelled
};

/// Throws ArgumentError on a non-finite iso or an invalid volume.
Mesh extract_isosurface(const Volume& volume, const IsoSurfaceOptions& options = {});

/// The same extraction into `out`, reusing its buffers and this object's scratch (the inside bits,
/// the row counts and offsets) from one call to the next: a surface re-extracted at another
/// threshold, or of the same volume again, allocates and first-touches no memory it already had
/// (on this VM each MB touched for the first time costs about 1.6 ms). The result is identical
/// to extract_isosurface's. Not for concurrent calls on one object.
class IsoSurfaceExtractor {
 public:
  IsoSurfaceExtractor();
  ~IsoSurfaceExtractor();
  IsoSurfaceExtractor(const IsoSurfaceExtractor&) = delete;
  IsoSurfaceExtractor& operator=(const IsoSurfaceExtractor&) = delete;
  void extract(const Volume& volume, const IsoSurfaceOptions& options, Mesh& out);

  struct Scratch;

 private:
  std::unique_ptr<Scratch> scratch_;
};

/// Named thresholds for CT (HU).
inline constexpr float kIsoBoneHU = 226.0f;  ///< InVesalius' bone threshold, the sample's own
inline constexpr float kIsoSkinHU = -500.0f; ///< skin/air boundary in CT (midway air -1000 .. fat -100)

}  // namespace og
