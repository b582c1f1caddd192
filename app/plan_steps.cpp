// The Plan steps: which are done, from the state alone, and the one to do next
// (plan_controller.h).
#include <algorithm>

#include "plan_controller.h"
#include "steps.h"
#include "planning/landmarks.h"

namespace og::app {

const char* plan_step_name(PlanStep step) {
  switch (step) {
    case PlanStep::Case: return "Case";
    case PlanStep::Landmarks: return "Landmarks";
    case PlanStep::Osteotomy: return "Osteotomy";
    case PlanStep::Segments: return "Segments";
    case PlanStep::Moves: return "Moves";
    case PlanStep::Check: return "Check";
    case PlanStep::Export: return "Export";
  }
  return "";
}

bool holder_removed(const PlanState& p) {
  return std::any_of(p.ops.begin(), p.ops.begin() + long(std::min(p.applied, p.ops.size())),
                     [](const plan::Operation& o) { return std::holds_alternative<plan::OpHolderRemove>(o.op); });
}

std::array<bool, kPlanStepCount> plan_steps_done(const PlanState& p, bool case_open) {
  std::array<bool, kPlanStepCount> d{};
  const auto applied = [&](auto is) {
    return std::any_of(p.ops.begin(), p.ops.begin() + long(p.applied), [&](const plan::Operation& o) { return is(o.op); });
  };
  const plan::CaseResult* r = p.result.get();
  d[size_t(PlanStep::Case)] = case_open;
  d[size_t(PlanStep::Landmarks)] = r && r->landmarks.size() >= 3;
  d[size_t(PlanStep::Osteotomy)] = applied([](const plan::Op& op) {
    return std::holds_alternative<plan::OpCutPlane>(op) || std::holds_alternative<plan::OpCutCurve>(op) ||
           std::holds_alternative<plan::OpTemplate>(op);
  });
  d[size_t(PlanStep::Segments)] = r && r->segments.size() >= 2;
  d[size_t(PlanStep::Moves)] = r && std::any_of(r->segments.begin(), r->segments.end(), [](const plan::CaseSegment& s) { return s.moved(); });
  d[size_t(PlanStep::Check)] = d[size_t(PlanStep::Moves)] && std::none_of(r->collisions.begin(), r->collisions.end(), [](const plan::SegmentCollision& k) {
                                 return !k.result.pairs.empty();
                               });
  d[size_t(PlanStep::Export)] = r && p.saved_result == p.result;
  return d;
}

PlanStep suggested_plan_step(const std::array<bool, kPlanStepCount>& done) { return first_step_not_done<PlanStep>(done); }

int next_unplaced_landmark(int from, const plan::LandmarkSet& placed) {
  const auto& standard = plan::standard_landmarks();
  const int n = int(standard.size());
  for (int k = 1; k <= n; ++k) {
    const int i = (from + k) % n;
    if (!placed.find(std::string(standard[size_t(i)].name))) return i;
  }
  return from;
}

}  // namespace og::app
