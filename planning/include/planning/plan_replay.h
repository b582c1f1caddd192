#pragma once
// Replaying a plan: the operations of a script, in order, on a CT, give the case — the bone label
// volume after all cuts, the segments with their names and watertight surfaces, the landmarks
// and which segment each lies on. The same operations give the same case, byte for byte.
#include <memory>
#include <string>
#include <vector>

#include "engine/mesh.h"
#include "engine/progress.h"
#include "engine/volume.h"
#include "planning/landmarks.h"
#include "planning/osteotomy.h"
#include "planning/plan_script.h"

namespace og::plan {

/// A bone segment of the case.
struct CaseSegment {
  std::string name;              ///< "segment-<label>" until a `name` operation names it
  uint16_t label = 0;            ///< its label in CaseResult::labels (0 for imported meshes)
  size_t voxels = 0;
  double volume_mm3 = 0;
  Eigen::Vector3d centroid_mm{0, 0, 0};
  Eigen::Vector3f color{0.93f, 0.89f, 0.80f};
  std::shared_ptr<const Mesh> mesh;  ///< CT frame, watertight for label segments
  bool imported = false;             ///< from an `import` operation (a mesh made elsewhere)
};

struct CaseResult {
  std::vector<Operation> operations;     ///< what was replayed
  std::string volume_path;
  std::shared_ptr<const Volume> volume;
  float threshold_lo_hu = 0, threshold_hi_hu = 0;
  double resample_mm = 0;
  std::shared_ptr<LabelVolume> labels;   ///< null until a `threshold`
  LandmarkSet landmarks;                 ///< with segments assigned
  std::vector<CaseSegment> segments;     ///< in label order, then imported ones
  std::vector<Segment> fragments;        ///< small pieces the last split merged or dropped
  std::vector<std::string> report;       ///< one line per operation: what it did
};

struct ReplayOptions {
  std::string volume_path;                 ///< overrides the script's `load` when not empty
  std::shared_ptr<const Volume> volume;    ///< an already loaded CT (skips reading); with volume_path as its name
  std::string base_dir;                    ///< relative paths in the script are taken from here
  bool surfaces = true;                    ///< extract segment surfaces at the end
  int threads = 0;
  Progress* progress = nullptr;
};

/// Replays `ops`. Throws ScriptError naming the operation's line when one cannot be carried out
/// (e.g. a cut before any threshold, a name that matches no segment) and og::IoError for files.
CaseResult replay(const std::vector<Operation>& ops, const ReplayOptions& options);

/// Writes the case into `out_dir` (created if needed): case.json (versioned schema), one binary STL
/// per segment under segments/, landmarks.mrk.json and landmarks.csv, plan.ogplan (the canonical
/// script) and report.txt. Every file is written atomically.
void write_case(const CaseResult& result, const std::string& out_dir);

}  // namespace og::plan
