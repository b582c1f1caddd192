#pragma once
// The navigation plan (navigation-plan.json, docs/file-formats.md): all that navigation reads of
// a plan, and all of planning that og_navigation includes. The segments with their planned moves,
// the points of interest initial and planned, the anatomical frame; written by write_exports()
// (planning/plan_export.h), read strictly here.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>
#include <vector>

#include "planning/anatomical_frame.h"

namespace og::plan {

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
