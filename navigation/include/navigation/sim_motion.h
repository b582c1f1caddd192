#pragma once
// The scripted motion of a simulated tool, shared by the simulated NDI Polaris and the simulated
// OpenIGTLink server so that a scenario means the same thing over either protocol.
#include <Eigen/Geometry>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace og::nav {

/// One simulated tool. Its noise-free pose at device frame f (time t = f / frame rate):
///   translation  t_tracker_tool_mm(f) = center_mm + amplitude_mm * sin(2 pi f / period_frames) * axis
///   rotation     R(f) = AngleAxis(rotation_amplitude_deg * sin(2 pi f / period_frames), rotation_axis)
///                       * q_tracker_tool
/// then, when `move` is set, blended linearly (translation) / by slerp (rotation) from that pose
/// towards T_tracker_target over frames [move_start_frame, move_start_frame + move_frames].
/// With a tour, center_mm is replaced from tour.start_frame on by the tour's position (the sine
/// stays on top: a probe resting in a divot of a body that moves with the patient's breathing
/// moves with it when both have the same sine).
///
/// A tour: the tool rests at each stop in turn. Leg i (i = 0, 1, ...) lasts travel_frames +
/// rest_frames: a straight glide from the previous stop (center_mm before the first stop of the
/// first round) over travel_frames, then rest_frames at stop i. With loop it starts again at stop 0
/// (gliding from the last stop); without, it stays at the last stop.
struct SimTour {
  std::vector<Eigen::Vector3d> stops_mm;  ///< tracker frame; empty: no tour
  std::uint64_t start_frame = 0;          ///< the first frame of the first glide
  std::uint64_t travel_frames = 1;        ///< >= 1
  std::uint64_t rest_frames = 1;          ///< >= 1
  bool loop = true;
};

/// Where a tour puts its tool's centre at device frame `frame` (`before` until it starts).
Eigen::Vector3d tour_position(const SimTour& tour, const Eigen::Vector3d& before, std::uint64_t frame);

struct SimTool {
  std::string name = "tool";                                        ///< tool / device name
  std::uint8_t handle = 0x0A;                                       ///< NDI port handle (non-zero)
  Eigen::Vector3d center_mm = Eigen::Vector3d(0, 0, -1500);         ///< motion centre, tracker frame
  double amplitude_mm = 20.0;                                       ///< sine amplitude along `axis`
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();                  ///< translation direction (normalised on use)
  double period_frames = 120.0;                                     ///< sine period, device frames (> 0)
  Eigen::Quaterniond q_tracker_tool = Eigen::Quaterniond::Identity();  ///< base rotation
  double rotation_amplitude_deg = 0.0;                              ///< sine rotation amplitude
  Eigen::Vector3d rotation_axis = Eigen::Vector3d::UnitZ();         ///< rotation axis (normalised on use)
  bool move = false;                                                ///< glide to T_tracker_target
  Eigen::Isometry3d T_tracker_target = Eigen::Isometry3d::Identity();  ///< where the glide ends
  std::uint64_t move_start_frame = 0;                               ///< first frame of the glide
  std::uint64_t move_frames = 1;                                    ///< glide length (>= 1)
  SimTour tour;                                                     ///< stops to rest at in turn (none: empty)
};

/// The noise-free pose T_tracker_tool of `tool` at device frame `frame` (the formula above).
Eigen::Isometry3d sim_pose(const SimTool& tool, std::uint64_t frame);

/// sim_pose plus isotropic Gaussian translation noise of 3-D RMS `noise_rms_mm` (each axis
/// sigma = rms / sqrt 3) drawn from `rng`.
Eigen::Isometry3d sim_noisy_pose(const SimTool& tool, std::uint64_t frame, double noise_rms_mm, std::mt19937_64& rng);

}  // namespace og::nav
