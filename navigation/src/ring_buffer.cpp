// LatestPerTool: the non-template half of navigation/ring_buffer.h.
#include "navigation/ring_buffer.h"

#include <algorithm>

namespace og::nav {

void LatestPerTool::update(const TrackerSample& sample) {
  const std::string_view name = sample.name();
  for (TrackerSample& held : latest_) {
    if (held.name() == name) {
      if (sample.host_time_ns >= held.host_time_ns) held = sample;
      return;
    }
  }
  latest_.push_back(sample);
}

std::optional<ToolReading> LatestPerTool::find(std::string_view tool, std::int64_t now_ns) const {
  // Names are stored truncated; compare against the truncated query so long names still match.
  const std::string_view key = tool.substr(0, std::min(tool.size(), kToolNameBytes - 1));
  for (const TrackerSample& held : latest_) {
    if (held.name() == key) return ToolReading{held, now_ns - held.host_time_ns};
  }
  return std::nullopt;
}

std::vector<ToolReading> LatestPerTool::all(std::int64_t now_ns) const {
  std::vector<ToolReading> out;
  out.reserve(latest_.size());
  for (const TrackerSample& held : latest_) out.push_back(ToolReading{held, now_ns - held.host_time_ns});
  std::sort(out.begin(), out.end(),
            [](const ToolReading& a, const ToolReading& b) { return a.sample.name() < b.sample.name(); });
  return out;
}

}  // namespace og::nav
