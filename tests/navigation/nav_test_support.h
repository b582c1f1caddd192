#pragma once
// Helpers shared by the navigation tests (tests/navigation, and the CLI tests of tests/app that
// build tracker recordings).
#include <Eigen/Geometry>

#include <cstdint>

#include "navigation/tracker_sample.h"

namespace og::test {

/// The rigid transform rotating by `angle` (rad) about `axis`, then translating by t (mm).
inline Eigen::Isometry3d pose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

/// A sample of `tool` at pose T in device frame `frame` of a 50 Hz tracker (device time
/// 0.02 s per frame, host time 20 ms per frame).
inline og::nav::TrackerSample sample(const char* tool, const Eigen::Isometry3d& T, std::uint64_t frame,
                                     og::nav::ToolStatus status = og::nav::ToolStatus::Ok) {
  og::nav::TrackerSample s;
  s.set_tool_name(tool);
  s.set_T_tracker_tool(T.matrix());
  s.device_frame = frame;
  s.device_time_s = 0.02 * double(frame);
  s.host_time_ns = 20'000'000LL * static_cast<std::int64_t>(frame);
  s.status = status;
  return s;
}

/// A sample of `tool` at pose T in device frame `frame`, received at host time `host_time_ns`.
inline og::nav::TrackerSample sample_at(const char* tool, const Eigen::Isometry3d& T, std::int64_t host_time_ns, std::uint64_t frame,
                                        og::nav::ToolStatus status = og::nav::ToolStatus::Ok) {
  og::nav::TrackerSample s;
  s.set_tool_name(tool);
  s.set_T_tracker_tool(T.matrix());
  s.device_frame = frame;
  s.host_time_ns = host_time_ns;
  s.status = status;
  return s;
}

}  // namespace og::test
