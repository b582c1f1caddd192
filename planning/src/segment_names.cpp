#include "planning/segment_names.h"

#include <algorithm>
#include <array>
#include <string_view>

namespace og::plan {

std::vector<OpName> anatomical_segment_names(const CaseResult& result) {
  struct Rule {
    std::string_view name, landmark;
  };
  constexpr std::array<Rule, 3> kRules{{{"skull", "N"}, {"maxilla", "U1"}, {"mandible", "L1"}}};
  std::array<std::string, kRules.size()> on;  // the segment each rule's landmark lies on
  for (size_t i = 0; i < kRules.size(); ++i)
    if (const Landmark* l = result.landmarks.find(kRules[i].landmark)) on[i] = l->segment;
  std::vector<OpName> out;
  for (size_t i = 0; i < kRules.size(); ++i) {
    if (on[i].empty()) continue;
    const bool shared = std::count(on.begin(), on.end(), on[i]) > 1;
    const bool default_name = on[i].rfind("segment-", 0) == 0;
    const bool taken = result.find_segment(std::string(kRules[i].name)) != nullptr;
    if (shared || !default_name || taken || !result.find_segment(on[i])) continue;
    OpName n;
    n.segment = std::string(kRules[i].name);
    n.by = OpName::By::Landmark;
    n.landmark = std::string(kRules[i].landmark);
    out.push_back(std::move(n));
  }
  return out;
}

}  // namespace og::plan
