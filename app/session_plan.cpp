// Plan editing in the window: the same operations the plan script has, replayed on the worker.
#include <algorithm>
#include <filesystem>

#include "engine/error.h"
#include "engine/file_io.h"
#include "session.h"

namespace og::app {

void Session::plan_push(plan::Op op) {
  PlanState& p = state_.plan;
  if (!state_.case_data.volume) {
    p.message = "Open a case first.";
    return;
  }
  p.ops.resize(p.applied);
  // Cuts act on the bone label volume: the first one brings the threshold the surface was made at.
  const bool needs_labels = std::holds_alternative<plan::OpCutPlane>(op) || std::holds_alternative<plan::OpCutCurve>(op) ||
                            std::holds_alternative<plan::OpSplit>(op);
  const bool has_threshold = std::any_of(p.ops.begin(), p.ops.end(), [](const plan::Operation& o) {
    return std::holds_alternative<plan::OpThreshold>(o.op);
  });
  if (needs_labels && !has_threshold) {
    plan::OpThreshold t;
    t.lo_hu = state_.case_data.bone_iso_hu;
    p.ops.push_back({t, 0});
  }
  p.ops.push_back({std::move(op), 0});
  p.applied = p.ops.size();
  replay_plan();
}

void Session::plan_undo() {
  if (state_.plan.applied == 0) return;
  --state_.plan.applied;
  replay_plan();
}

void Session::plan_redo() {
  if (state_.plan.applied >= state_.plan.ops.size()) return;
  ++state_.plan.applied;
  replay_plan();
}

void Session::plan_load(const std::string& path) {
  try {
    auto ops = plan::parse_script(read_whole_file(path));
    state_.plan.ops = std::move(ops);
    state_.plan.applied = state_.plan.ops.size();
    state_.plan.message = "Loaded " + path;
    replay_plan();
  } catch (const std::exception& e) {
    state_.plan.message = std::string("Not loaded: ") + e.what();
  }
}

void Session::plan_save(const std::string& path) {
  try {
    std::vector<plan::Operation> applied(state_.plan.ops.begin(), state_.plan.ops.begin() + long(state_.plan.applied));
    write_file_atomic(path, plan::to_script(applied));
    state_.plan.message = "Saved " + std::to_string(applied.size()) + " operations to " + path;
  } catch (const std::exception& e) {
    state_.plan.message = std::string("Not saved: ") + e.what();
  }
}

void Session::replay_plan() {
  auto volume = state_.case_data.volume;
  if (!volume) return;
  const size_t applied = state_.plan.applied;
  std::vector<plan::Operation> ops(state_.plan.ops.begin(), state_.plan.ops.begin() + long(applied));
  const std::string path = state_.case_data.path;
  start_job("Replaying the plan", [this, volume, ops, applied, path](Progress& progress) {
    plan::ReplayOptions opt;
    opt.volume = volume;
    opt.volume_path = path;
    opt.progress = &progress;
    try {
      auto r = std::make_shared<const plan::CaseResult>(plan::replay(ops, opt));
      post([this, r, applied] { apply_plan_result(r, applied); });
    } catch (const plan::ScriptError& e) {
      const std::string msg = e.what();
      post([this, msg] { state_.plan.message = "Plan error: " + msg; });
    }
  });
}

void Session::apply_plan_result(std::shared_ptr<const plan::CaseResult> r, size_t applied) {
  if (applied != state_.plan.applied) return;  // a newer replay is on its way
  for (gfx::MeshId id : segment_gpu_) renderer_.release(id);
  segment_gpu_.clear();
  PlanState& p = state_.plan;
  p.result = r;
  p.segment_visible.assign(r->segments.size(), true);
  p.segment_opacity.assign(r->segments.size(), 1.0f);
  for (const auto& s : r->segments) segment_gpu_.push_back(s.mesh ? renderer_.upload(*s.mesh) : -1);
  p.message = r->report.empty() ? "Plan replayed" : r->report.back();
}

}  // namespace og::app
