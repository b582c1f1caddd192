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

/// The navigation plan's format name and the schema version this code writes and reads.
inline constexpr std::string_view kNavigationPlanFormat = "orthoguide-navigation-plan";
inline constexpr int kNavigationPlanSchemaVersion = 1;

/// A bone segment of the plan.
struct NavigationSegment {
  std::string name;
  std::string mesh;          ///< initial-position STL, relative to the plan's folder; "" = no surface
  std::string planned_mesh;  ///< planned-position STL, relative to the plan's folder; "" = no surface
  Eigen::Vector3f color{0.93f, 0.89f, 0.80f};  ///< linear RGB in [0, 1]
  /// Maps mesh-file coordinates into the CT frame (identity: the meshes are written in it).
  Eigen::Isometry3d T_ct_initial = Eigen::Isometry3d::Identity();
  /// The planned move, CT frame: a point at p in the initial position is at T_plan_init * p.
  Eigen::Isometry3d T_plan_init = Eigen::Isometry3d::Identity();
};

/// A landmark: where it is in the CT and where the plan puts it (CT frame, mm).
struct PointOfInterest {
  std::string name;
  std::string segment;  ///< "" = on no segment (it does not move)
  Eigen::Vector3d initial_ct_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d planned_ct_mm = Eigen::Vector3d::Zero();
};

/// The contents of navigation-plan.json.
struct NavigationPlan {
  AnatomicalFrame frame;                   ///< T_anat_ct and its source ("ct" or "nhp")
  std::vector<NavigationSegment> segments;
  std::vector<PointOfInterest> points;     ///< in the case's landmark order
  std::string folder;                      ///< the folder the plan was read from ("" when built)

  /// A path of the plan (a segment's mesh) resolved against `folder`.
  std::string file(const std::string& relative) const;
  const NavigationSegment* find_segment(const std::string& name) const;
};

/// The plan of a case, as write_exports() writes it (folder left empty). A landmark missing from
/// r.initial_landmarks is taken to be where T_plan_init^-1 of its segment puts it (where it is,
/// when on no segment). Throws og::ArgumentError as write_exports() does.
NavigationPlan navigation_plan_of(const CaseResult& r);

/// The JSON text of a plan: format, schema_version, units "mm", frame "CT (DICOM patient LPS)",
/// anatomical_frame {source, T_anat_ct}, segments and points_of_interest; every transform as 4
/// rows of 4 numbers.
std::string format_navigation_plan(const NavigationPlan& plan);

/// Parses a plan's JSON text, strictly: every field present with its type, no unknown fields, the
/// format name and schema version this code reads, units "mm" and the CT frame, finite numbers,
/// rigid transforms (|R^T R - I| <= 1e-6, det R > 0, last row 0 0 0 1), colours in [0, 1], unique
/// segment and point names, point segments that the plan has, mesh paths relative and inside the
/// plan's folder. Throws og::IoError(source_name, "<field>: <problem>"), e.g.
/// "segments[1].T_plan_init: not a rotation (|R^T R - I| = 0.02)".
NavigationPlan parse_navigation_plan(std::string_view text, const std::string& source_name);

/// Reads navigation-plan.json (parse_navigation_plan) and checks that every mesh it names is a
/// file; sets `folder` to the file's folder. Throws og::IoError(path, problem).
NavigationPlan read_navigation_plan(const std::string& path);

}  // namespace og::plan
