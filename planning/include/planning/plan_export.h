#pragma once
// Plan exports: what a replayed case gives navigation and other tools (docs/file-formats.md,
// "Plan exports"). write_exports() writes, into the case folder:
//
//   navigation-plan.json       the plan navigation reads (read_navigation_plan): segments with their
//                              mesh files and transforms, points of interest, the anatomical frame
//   segments/<name>.stl        each segment in its initial (CT) position (unless write_case did)
//   planned/<name>.stl         each segment moved by its T_plan_init
//   case.glb                   glTF 2.0 scene: one node per segment at its planned position and an
//                              animation "initial-to-planned"; landmarks as named empty nodes
//   landmark-movements.csv     every landmark: initial and planned CT position, movement in the
//                              anatomical frame, distance
//   transforms/<name>.tfm      ITK transform per segment; applied in 3D Slicer to the initial
//                              segment model it moves it to its planned position
//   transforms/<name>.inverse.tfm   its inverse (T_plan_init itself in ITK's file convention)
//
// All positions are in the CT frame (DICOM patient LPS), millimetres, except where a file says
// otherwise (case.glb's root node converts to glTF's y-up metres). Every file is written
// atomically; navigation-plan.json comes last, so it only ever names files that were written.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>
#include <vector>

#include "planning/navigation_plan.h"
#include "planning/plan_replay.h"
#include "planning/relocation.h"

namespace og::plan {

/// The file name (without extension) of a segment's files: the name with every character other
/// than an ASCII letter, digit, '-' or '_' replaced by '_'; "segment" for an empty name.
std::string segment_file_name(const std::string& segment);

/// What write_exports() writes besides the exports proper.
struct ExportOptions {
  /// Also write segments/<name>.stl (the initial-position meshes the plan file names). write_case()
  /// writes them itself and passes false.
  bool initial_meshes = true;
};

/// Writes the exports listed above into `out_dir` (created if needed). Throws og::ArgumentError
/// before writing anything when the case cannot be exported as it is (two segments with the same
/// name or file name, a T_plan_init or frame that is not rigid and finite, a landmark on a segment
/// the case does not have) and og::IoError(path, problem) when a file or folder cannot be written.
void write_exports(const CaseResult& r, const std::string& out_dir, const ExportOptions& options = {});

// ---- the navigation plan --------------------------------------------------------------------------

/// The plan of a case, as write_exports() writes it (folder left empty). A landmark missing from
/// r.initial_landmarks is taken to be where T_plan_init^-1 of its segment puts it (where it is,
/// when on no segment). Throws og::ArgumentError as write_exports() does.
NavigationPlan navigation_plan_of(const CaseResult& r);

}  // namespace og::plan
