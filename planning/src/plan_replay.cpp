#include "planning/plan_replay.h"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <type_traits>
#include <nlohmann/json.hpp>

#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/isosurface.h"
#include "engine/mesh_io.h"
#include "engine/mesh_ops.h"
#include "engine/paths.h"
#include "engine/volume_io.h"
#include "planning/templates.h"

namespace og::plan {
namespace {

namespace fs = std::filesystem;

// Distinct segment colours (bone first, then hues a surgeon can tell apart on a dark background).
const Eigen::Vector3f kPalette[] = {{0.93f, 0.89f, 0.80f}, {0.95f, 0.55f, 0.45f}, {0.45f, 0.70f, 0.95f},
                                    {0.55f, 0.85f, 0.55f}, {0.95f, 0.80f, 0.35f}, {0.75f, 0.55f, 0.90f},
                                    {0.40f, 0.85f, 0.85f}, {0.90f, 0.60f, 0.75f}};

std::string fmt3(const Eigen::Vector3d& p) {
  char b[96];
  std::snprintf(b, sizeof b, "(%.1f, %.1f, %.1f) mm", p.x(), p.y(), p.z());
  return b;
}

// "sample" is the bundled sample case; "~/" is the home folder; other relative paths are taken
// from the script's folder.
std::string resolve(const std::string& path, const std::string& base) {
  if (path == "sample") return sample_case_path();
  if (path.rfind("~/", 0) == 0)
    if (const char* home = std::getenv("HOME")) return std::string(home) + path.substr(1);
  if (path.empty() || base.empty() || fs::path(path).is_absolute()) return path;
  return (fs::path(base) / path).lexically_normal().string();
}

struct Replayer {
  const ReplayOptions& opt;
  CaseResult r;
  std::vector<Segment> split_segments;  // of the last split
  bool split_done = false;

  explicit Replayer(const ReplayOptions& o) : opt(o) {}

  [[noreturn]] static void fail(const Operation& op, const std::string& what) { throw ScriptError(op.line, what); }

  LabelVolume& labels(const Operation& op, const char* what) {
    if (!r.labels) fail(op, std::string(what) + " needs a bone label volume first (a 'threshold' line)");
    return *r.labels;
  }

  void run(const Operation& op) {
    std::visit([&](const auto& o) { this->apply(op, o); }, op.op);
  }

  void apply(const Operation& op, const OpLoad& o) {
    if (opt.volume || !opt.volume_path.empty()) {
      r.report.push_back("load: skipped, the volume was given on the command line");
      return;
    }
    r.volume_path = resolve(o.path, opt.base_dir);
    try {
      r.volume = std::make_shared<const Volume>(read_volume(r.volume_path));
    } catch (const IoError& e) {
      fail(op, e.what());
    }
    r.report.push_back("load: " + r.volume_path);
  }

  void apply(const Operation& op, const OpThreshold& o) {
    if (!r.volume) fail(op, "threshold needs a volume first (a 'load' line or --volume)");
    try {
      r.labels = std::make_shared<LabelVolume>(bone_mask(*r.volume, o.lo_hu, o.hi_hu, o.resample_mm, opt.threads));
    } catch (const ArgumentError& e) {
      fail(op, e.what());
    }
    r.threshold_lo_hu = o.lo_hu;
    r.threshold_hi_hu = o.hi_hu;
    r.resample_mm = o.resample_mm;
    split_done = false;
    char b[160];
    std::snprintf(b, sizeof b, "threshold: %.0f..%.0f HU%s, %zu bone voxels", double(o.lo_hu), double(o.hi_hu),
                  o.resample_mm > 0 ? (" resampled to " + std::to_string(o.resample_mm).substr(0, 4) + " mm").c_str() : "",
                  r.labels->count(1));
    r.report.push_back(b);
  }

  void apply(const Operation& op, const OpLandmark& o) {
    try {
      if (r.landmarks.find(o.name)) r.landmarks.move(o.name, o.p_mm);
      else r.landmarks.add(o.name, o.p_mm);
    } catch (const ArgumentError& e) {
      fail(op, e.what());
    }
    r.report.push_back("landmark " + o.name + " at " + fmt3(o.p_mm));
  }

  // Applies a plane or curve cut to the label volume; the next name/join needs a new split.
  template <typename Cut>
  void cut(const Operation& op, const Cut& c, std::string report_line) {
    LabelVolume& lv = labels(op, "a cut");
    try {
      apply_cut(lv, c, opt.threads);
    } catch (const ArgumentError& e) {
      fail(op, e.what());
    }
    split_done = false;
    r.report.push_back(std::move(report_line));
  }

  void apply(const Operation& op, const OpCutPlane& o) {
    PlaneCut c;
    c.point_mm = o.point_mm;
    c.normal = o.normal;
    c.radius_mm = o.radius_mm;
    c.polygon_mm = o.polygon_mm;
    c.kerf_mm = o.kerf_mm;
    cut(op, c, "cut plane " + o.name + " through " + fmt3(o.point_mm));
  }

  void apply(const Operation& op, const OpCutCurve& o) {
    CurveCut c;
    c.points_mm = o.points_mm;
    c.closed = o.closed;
    c.direction = o.direction;
    c.depth_mm = o.depth_mm;
    c.kerf_mm = o.kerf_mm;
    cut(op, c, "cut curve " + o.name + " (" + std::to_string(o.points_mm.size()) + " points)");
  }

  void apply(const Operation& op, const OpSplit& o) {
    LabelVolume& lv = labels(op, "split");
    // Cuts act on bone: every non-zero voxel is bone, whatever an earlier split called it.
    SplitReport rep = split(lv, o.min_fragment_mm3, o.merge ? FragmentPolicy::MergeIntoLargestNeighbour : FragmentPolicy::Drop,
                            2.0, opt.threads);
    r.segments.erase(std::remove_if(r.segments.begin(), r.segments.end(), [](const CaseSegment& s) { return !s.imported; }),
                     r.segments.end());
    std::vector<CaseSegment> fresh;
    for (const Segment& s : rep.segments) {
      CaseSegment cs;
      cs.name = "segment-" + std::to_string(s.label);
      cs.label = s.label;
      cs.voxels = s.voxels;
      cs.volume_mm3 = s.volume_mm3;
      cs.centroid_mm = s.centroid_mm;
      cs.color = kPalette[(s.label - 1) % std::size(kPalette)];
      fresh.push_back(std::move(cs));
    }
    r.segments.insert(r.segments.begin(), fresh.begin(), fresh.end());
    r.fragments = rep.fragments;
    split_done = true;
    char b[160];
    std::snprintf(b, sizeof b, "split: %zu segments, %zu fragments under %.0f mm3 %s", rep.segments.size(), rep.fragments.size(),
                  o.min_fragment_mm3, o.merge ? "merged into their neighbours" : "dropped");
    r.report.push_back(b);
  }

  void apply(const Operation& op, const OpName& o) {
    if (!split_done) fail(op, "name needs a 'split' after the last cut");
    uint16_t label = 0;
    std::string where;
    switch (o.by) {
      case OpName::By::Largest:
        label = 1;  // split labels by decreasing size
        where = "the largest segment";
        break;
      case OpName::By::Point:
        label = label_at(*r.labels, o.p_mm);
        where = fmt3(o.p_mm);
        break;
      case OpName::By::Landmark: {
        const Landmark* l = r.landmarks.find(o.landmark);
        if (!l) fail(op, "no landmark '" + o.landmark + "'");
        label = label_at(*r.labels, l->p_ct_mm);
        where = "landmark " + o.landmark;
        break;
      }
    }
    auto it = std::find_if(r.segments.begin(), r.segments.end(), [&](const CaseSegment& s) { return !s.imported && s.label == label; });
    if (label == 0 || it == r.segments.end()) fail(op, "no bone segment at " + where);
    if (it->name != "segment-" + std::to_string(it->label) && it->name != o.segment)
      fail(op, "the segment at " + where + " is already named '" + it->name + "' (join pieces with 'join')");
    for (const auto& s : r.segments)
      if (s.name == o.segment && &s != &*it) fail(op, "a segment is already named '" + o.segment + "'");
    const std::string old = it->name;
    it->name = o.segment;
    r.report.push_back("name " + o.segment + ": " + old + " (" + std::to_string(it->voxels) + " voxels) at " + where);
  }

  void apply(const Operation& op, const OpJoin& o) {
    if (!split_done) fail(op, "join needs a 'split' after the last cut");
    auto target = std::find_if(r.segments.begin(), r.segments.end(), [&](const CaseSegment& s) { return !s.imported && s.name == o.segment; });
    if (target == r.segments.end()) fail(op, "no segment named '" + o.segment + "' (name it first)");
    Eigen::Vector3d p = o.p_mm;
    std::string where = fmt3(p);
    if (o.by == OpName::By::Landmark) {
      const Landmark* l = r.landmarks.find(o.landmark);
      if (!l) fail(op, "no landmark '" + o.landmark + "'");
      p = l->p_ct_mm;
      where = "landmark " + o.landmark;
    }
    const uint16_t from = label_at(*r.labels, p);
    if (from == 0) fail(op, "no bone segment at " + where);
    if (from == target->label) {
      r.report.push_back("join " + o.segment + ": " + where + " is already part of it");
      return;
    }
    auto piece = std::find_if(r.segments.begin(), r.segments.end(), [&](const CaseSegment& s) { return !s.imported && s.label == from; });
    const uint16_t to = target->label;
    LabelVolume& lv = *r.labels;
    for (auto& v : lv.labels)
      if (v == from) v = to;
    // Volume-weighted centroid of the union.
    const double total = target->volume_mm3 + piece->volume_mm3;
    target->centroid_mm = (target->centroid_mm * target->volume_mm3 + piece->centroid_mm * piece->volume_mm3) / total;
    target->voxels += piece->voxels;
    target->volume_mm3 = total;
    const std::string piece_name = piece->name;
    r.segments.erase(piece);
    r.report.push_back("join " + o.segment + ": " + piece_name + " at " + where);
  }

  // A template expands, with the landmarks present now, into ordinary cuts, applied in order. The
  // report gives each expanded cut's script text, so the user can paste it into the script and edit.
  void apply(const Operation& op, const OpTemplate& o) {
    labels(op, "a template");
    std::vector<Op> cuts;
    try {
      cuts = expand_template(o, r.landmarks);
    } catch (const ArgumentError& e) {
      fail(op, e.what());
    }
    const std::string head = std::string("template ").append(template_word(o.kind)).append(": ");
    for (const Op& c : cuts) {
      std::visit([&](const auto& cut) {
        using T = std::decay_t<decltype(cut)>;
        if constexpr (std::is_same_v<T, OpCutPlane> || std::is_same_v<T, OpCutCurve>) this->apply(op, cut);
        else fail(op, "internal: a template expanded into a non-cut operation");
      }, c);
      r.report.back() = std::string(head).append(to_text(c));
    }
  }

  void apply(const Operation& op, const OpLandmarkRemove& o) {
    if (!r.landmarks.find(o.name)) fail(op, std::string("no landmark '").append(o.name).append("' to remove"));
    try {
      r.landmarks.remove(o.name);
    } catch (const ArgumentError& e) {
      fail(op, e.what());
    }
    r.report.push_back(std::string("landmark-remove ").append(o.name));
  }

  void apply(const Operation& op, const OpLandmarkRename& o) {
    if (!r.landmarks.find(o.old_name))
      fail(op, std::string("no landmark '").append(o.old_name).append("' to rename"));
    if (o.new_name != o.old_name && r.landmarks.find(o.new_name))
      fail(op, std::string("cannot rename landmark '").append(o.old_name).append("' to '").append(o.new_name).append(
                   "': a landmark of that name exists"));
    try {
      r.landmarks.rename(o.old_name, o.new_name);
    } catch (const ArgumentError& e) {
      fail(op, e.what());
    }
    r.report.push_back(std::string("landmark-rename ").append(o.old_name).append(" to ").append(o.new_name));
  }

  void apply(const Operation& op, const OpColor& o) {
    auto it = std::find_if(r.segments.begin(), r.segments.end(), [&](const CaseSegment& s) { return s.name == o.segment; });
    if (it == r.segments.end()) fail(op, std::string("no segment named '").append(o.segment).append("' to colour"));
    for (int a = 0; a < 3; ++a)
      if (!(o.rgb[a] >= 0 && o.rgb[a] <= 1)) fail(op, "colour components must be between 0 and 1");
    it->color = o.rgb.cast<float>();
    char b[96];
    std::snprintf(b, sizeof b, " (%.2f, %.2f, %.2f)", o.rgb.x(), o.rgb.y(), o.rgb.z());
    r.report.push_back(std::string("color ").append(o.segment).append(b));
  }

  void apply(const Operation& op, const OpLandmarksImport& o) {
    const std::string path = resolve(o.path, opt.base_dir);
    LandmarkSet in;
    try {
      in = read_landmarks(path);
    } catch (const std::exception& e) {
      fail(op, std::string("landmarks-import: ").append(e.what()));
    }
    size_t added = 0, moved = 0;
    for (const Landmark& l : in.list()) {
      try {
        if (r.landmarks.find(l.name)) {
          r.landmarks.move(l.name, l.p_ct_mm);
          ++moved;
        } else {
          r.landmarks.add(l.name, l.p_ct_mm);
          ++added;
        }
      } catch (const ArgumentError& e) {
        fail(op, std::string("landmarks-import ").append(path).append(": ").append(e.what()));
      }
    }
    r.report.push_back(std::string("landmarks-import ").append(path).append(": ").append(std::to_string(added)).append(
        " added, ").append(std::to_string(moved)).append(" moved"));
  }

  void apply(const Operation& op, const OpImport& o) {
    CaseSegment cs;
    cs.name = o.segment;
    cs.imported = true;
    for (const auto& s : r.segments)
      if (s.name == o.segment) fail(op, "a segment is already named '" + o.segment + "'");
    try {
      auto mesh = std::make_shared<Mesh>(read_mesh(resolve(o.path, opt.base_dir)));
      cs.volume_mm3 = mesh_signed_volume_mm3(*mesh);
      cs.mesh = std::move(mesh);
    } catch (const std::exception& e) {
      fail(op, e.what());
    }
    cs.color = kPalette[r.segments.size() % std::size(kPalette)];
    r.report.push_back("import " + o.segment + " from " + o.path);
    r.segments.push_back(std::move(cs));
  }

  // The iso-surface at the lower threshold of the CT values carrying `label` (all other voxels
  // taken as air), over the label's bounding box plus a margin, closed at the border.
  Mesh masked_ct_surface(uint16_t label) const {
    const LabelVolume& lv = *r.labels;
    const Volume& ct = *r.volume;
    std::array<int, 3> lo{lv.dims[0], lv.dims[1], lv.dims[2]}, hi{-1, -1, -1};
    for (int k = 0; k < lv.dims[2]; ++k)
      for (int j = 0; j < lv.dims[1]; ++j)
        for (int i = 0; i < lv.dims[0]; ++i)
          if (lv.labels[lv.index(i, j, k)] == label) {
            lo = {std::min(lo[0], i), std::min(lo[1], j), std::min(lo[2], k)};
            hi = {std::max(hi[0], i), std::max(hi[1], j), std::max(hi[2], k)};
          }
    if (hi[0] < 0) return {};
    Volume sub;
    for (int a = 0; a < 3; ++a) {
      lo[size_t(a)] = std::max(0, lo[size_t(a)] - 1);
      hi[size_t(a)] = std::min(lv.dims[size_t(a)] - 1, hi[size_t(a)] + 1);
      sub.dims[size_t(a)] = hi[size_t(a)] - lo[size_t(a)] + 1;
    }
    sub.spacing_mm = ct.spacing_mm;
    sub.direction = ct.direction;
    sub.origin_mm = ct.position_mm(lo[0], lo[1], lo[2]);
    sub.voxels.resize(sub.voxel_count());
    const int16_t air = -1024;
    for (int k = 0; k < sub.dims[2]; ++k)
      for (int j = 0; j < sub.dims[1]; ++j)
        for (int i = 0; i < sub.dims[0]; ++i) {
          const int gi = i + lo[0], gj = j + lo[1], gk = k + lo[2];
          const bool mine = lv.labels[lv.index(gi, gj, gk)] == label;
          sub.voxels[sub.index(i, j, k)] = mine ? ct.at(gi, gj, gk) : std::min<int16_t>(air, ct.at(gi, gj, gk));
        }
    IsoSurfaceOptions o;
    o.iso = r.threshold_lo_hu;
    o.threads = opt.threads;
    return extract_isosurface(sub, o);
  }

  void finish() {
    // Landmarks belong to the segment they lie on.
    if (r.labels && split_done) {
      for (const Landmark& l : std::vector<Landmark>(r.landmarks.list())) {
        const uint16_t label = label_at(*r.labels, l.p_ct_mm);
        std::string seg;
        for (const auto& s : r.segments)
          if (!s.imported && s.label == label && label != 0) seg = s.name;
        r.landmarks.assign_segment(l.name, seg);
      }
    }
    if (opt.surfaces && r.labels && split_done) {
      for (size_t i = 0; i < r.segments.size(); ++i) {
        CaseSegment& s = r.segments[i];
        if (s.imported) continue;
        // On the CT's own grid the segment's surface is the CT's iso-surface inside its label (as
        // smooth as the whole-bone surface; closed at the cut by the cleared kerf). A resampled
        // label grid has no CT values of its own: its binary surface is smoothed instead.
        s.mesh = std::make_shared<const Mesh>(r.resample_mm > 0 ? segment_surface(*r.labels, s.label, opt.threads, 10)
                                                                : masked_ct_surface(s.label));
        if (opt.progress) opt.progress->set(0.5f + 0.5f * float(i + 1) / float(r.segments.size()));
      }
    }
  }
};

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

std::string file_name_for(const std::string& segment) {
  std::string s;
  for (char c : segment) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s.empty() ? "segment" : s;
}

}  // namespace

CaseResult replay(const std::vector<Operation>& ops, const ReplayOptions& options) {
  Replayer rp(options);
  if (options.volume) {
    rp.r.volume = options.volume;
    rp.r.volume_path = options.volume_path;
  } else if (!options.volume_path.empty()) {
    rp.r.volume_path = options.volume_path;
    rp.r.volume = std::make_shared<const Volume>(read_volume(options.volume_path));
  }
  rp.r.operations = ops;
  for (size_t i = 0; i < ops.size(); ++i) {
    if (options.progress) {
      if (options.progress->cancel) throw Cancelled();
      options.progress->set(0.5f * float(i) / float(ops.size()));
    }
    rp.run(ops[i]);
  }
  rp.finish();
  return std::move(rp.r);
}

void write_case(const CaseResult& r, const std::string& out_dir) {
  std::error_code ec;
  fs::create_directories(fs::path(out_dir) / "segments", ec);
  if (ec) throw IoError(out_dir, "cannot create the output folder (" + ec.message() + ")");
  nlohmann::json j;
  j["format"] = "orthoguide-case";
  j["version"] = 1;
  j["frame"] = "CT (patient LPS, mm)";
  if (r.volume) {
    j["volume"] = {{"path", r.volume_path},
                   {"dimensions", r.volume->dims},
                   {"spacing_mm", vec(r.volume->spacing_mm)},
                   {"origin_mm", vec(r.volume->origin_mm)},
                   {"direction", {vec(r.volume->direction.col(0)), vec(r.volume->direction.col(1)), vec(r.volume->direction.col(2))}}};
  }
  if (r.labels) j["threshold_hu"] = {r.threshold_lo_hu, r.threshold_hi_hu};
  if (r.resample_mm > 0) j["resample_mm"] = r.resample_mm;
  j["operations"] = nlohmann::json::array();
  for (const auto& op : r.operations) j["operations"].push_back(to_text(op.op));
  j["landmarks"] = nlohmann::json::array();
  for (const auto& l : r.landmarks.list()) j["landmarks"].push_back({{"name", l.name}, {"position_mm", vec(l.p_ct_mm)}, {"segment", l.segment}});
  j["segments"] = nlohmann::json::array();
  for (const auto& s : r.segments) {
    nlohmann::json js = {{"name", s.name}, {"label", s.label}, {"voxels", s.voxels}, {"volume_mm3", s.volume_mm3},
                         {"centroid_mm", vec(s.centroid_mm)}, {"color", {s.color.x(), s.color.y(), s.color.z()}},
                         {"imported", s.imported}};
    if (s.mesh) {
      const std::string rel = "segments/" + file_name_for(s.name) + ".stl";
      write_stl(*s.mesh, (fs::path(out_dir) / rel).string());
      const MeshTopology t = mesh_topology(*s.mesh);
      js["mesh"] = rel;
      js["triangles"] = s.mesh->triangle_count();
      js["watertight"] = t.watertight();
      js["surface_volume_mm3"] = mesh_signed_volume_mm3(*s.mesh);
    }
    j["segments"].push_back(js);
  }
  j["fragments"] = nlohmann::json::array();
  for (const auto& f : r.fragments) j["fragments"].push_back({{"voxels", f.voxels}, {"volume_mm3", f.volume_mm3}, {"centroid_mm", vec(f.centroid_mm)}});
  write_file_atomic((fs::path(out_dir) / "case.json").string(), j.dump(2) + "\n");
  write_landmarks_markups_json((fs::path(out_dir) / "landmarks.mrk.json").string(), r.landmarks);
  write_landmarks_csv((fs::path(out_dir) / "landmarks.csv").string(), r.landmarks);
  write_file_atomic((fs::path(out_dir) / "plan.ogplan").string(), to_script(r.operations));
  std::string rep = "OrthoGuide plan report\n\n";
  for (const auto& line : r.report) rep += "- " + line + "\n";
  rep += "\nSegments:\n";
  for (const auto& s : r.segments) {
    char b[200];
    std::snprintf(b, sizeof b, "  %-16s %9.1f mm3%s\n", s.name.c_str(), s.volume_mm3, s.imported ? "  (imported)" : "");
    rep += b;
  }
  rep += "\nLandmarks:\n";
  for (const auto& l : r.landmarks.list()) rep += "  " + l.name + " " + fmt3(l.p_ct_mm) + " on " + (l.segment.empty() ? "(no segment)" : l.segment) + "\n";
  write_file_atomic((fs::path(out_dir) / "report.txt").string(), rep);
}

}  // namespace og::plan
