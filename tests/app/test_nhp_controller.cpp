// NHP mode's controller (app/nhp_controller.h) on its own, without a window or a GL context:
// actions in, state out, the jobs run inline. The camera against eq. 11 in closed form; the solve
// against the pose that made the photo markers (projected through nhp::head_rotation_cam_ct, the
// simulator's model, not the solver's); the `frame nhp` effect against nhp::nhp_rotation; the
// editing actions against the numbering a user sees.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "engine/frames.h"
#include "nhp/calibration.h"
#include "nhp/simulate.h"
#include "nhp_controller.h"

namespace {

namespace fs = std::filesystem;
namespace act = og::app::nhp_action;
using og::app::NhpController;
using og::app::NhpState;

constexpr int kWidth = 4288, kHeight = 2848;  // the thesis's Nikon D300 photographs

std::shared_ptr<const og::Image> blank_photo(int w = kWidth, int h = kHeight) {
  auto img = std::make_shared<og::Image>();
  img->width = w;
  img->height = h;
  return img;
}

// Ten marker centres on a face-sized, deliberately irregular layout (CT frame, LPS: anterior is -y).
std::vector<og::nhp::CtMarker> ct_markers() {
  const Eigen::Vector3d p[] = {{0, -95, 60},  {-35, -85, 55}, {40, -82, 48}, {-5, -105, 10}, {-48, -70, 0},
                               {52, -72, -6}, {3, -98, -30},  {-22, -88, -55}, {27, -86, -60}, {12, -90, 85}};
  std::vector<og::nhp::CtMarker> out;
  for (const auto& c : p) {
    og::nhp::CtMarker m;
    m.centre_ct_mm = c;
    m.outward_ct = Eigen::Vector3d(0, -1, 0);
    m.volume_mm3 = 33.5;
    m.score = 1;
    out.push_back(m);
  }
  return out;
}

// The photo markers of `markers` seen by `camera` with the head at `pose`, the face centre 1 m in
// front of the lens; listed in another order than the CT's (the pairing is the solver's to find).
std::vector<og::nhp::PhotoMarker> photo_markers(const std::vector<og::nhp::CtMarker>& markers, const og::nhp::CameraModel& camera,
                                                const og::HeadAngles& pose) {
  const Eigen::Matrix3d R_cam_ct = og::nhp::head_rotation_cam_ct(pose);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& m : markers) centroid += m.centre_ct_mm / double(markers.size());
  const Eigen::Vector3d t_cam_ct_mm = Eigen::Vector3d(0, 0, 1000) - R_cam_ct * centroid;
  std::vector<og::nhp::PhotoMarker> out;
  for (size_t i = 0; i < markers.size(); ++i) {
    og::nhp::PhotoMarker pm;
    pm.centre_px = camera.project(R_cam_ct * markers[(i * 3) % markers.size()].centre_ct_mm + t_cam_ct_mm);
    pm.radius_px = 14;
    pm.contrast_gray = 120;
    pm.score = 1;
    out.push_back(pm);
  }
  return out;
}

TEST(NhpController, TheCameraIsEq11FromTheLensFieldsOrTheCalibrationRead) {
  NhpController c;
  c.update();
  EXPECT_FALSE(c.state().camera);
  EXPECT_NE(c.state().camera_problem.find("photograph"), std::string::npos) << c.state().camera_problem;
  c.state().photo = blank_photo();
  c.update();
  ASSERT_TRUE(c.state().camera) << c.state().camera_problem;
  // Eq. 11: f_px = focal / sensor width * image width (the defaults: 105 mm lens, 23.6 mm sensor).
  EXPECT_NEAR(c.state().camera->f_px, double(105.0f) / double(23.6f) * kWidth, 1e-9);  // the fields are floats
  EXPECT_NEAR(c.state().camera->cx_px, 0.5 * kWidth, 1e-12);
  c.apply(act::SetLens{50.0f, 23.6f, 0.0f}, {});
  EXPECT_NEAR(c.state().camera->f_px, 50.0 / double(23.6f) * kWidth, 1e-9);  // the field is a float
  c.apply(act::SetLens{50.0f, 23.6f, 9000.0f}, {});  // f in pixels wins
  EXPECT_NEAR(c.state().camera->f_px, 9000.0, 1e-9);

  // A calibration is read only when asked for (no draw function reads a file); it overrides the
  // fields, for photographs of its size only.
  const fs::path dir = fs::temp_directory_path() / "og-nhp-controller";
  fs::create_directories(dir);
  og::nhp::CameraModel cal = og::nhp::CameraModel::from_lens(kWidth, kHeight, 105.0, 23.6);
  cal.f_px = 19000.5;
  og::nhp::write_camera_json(cal, (dir / "camera.json").string());
  c.apply(act::SetText{act::SetText::Field::CameraFile, (dir / "camera.json").string()}, {});
  EXPECT_FALSE(c.state().calibration) << "typing is not reading";
  EXPECT_NEAR(c.state().camera->f_px, 9000.0, 1e-9);
  c.apply(act::LoadCalibration{}, {});
  ASSERT_TRUE(c.state().calibration) << c.state().message;
  EXPECT_NEAR(c.state().camera->f_px, 19000.5, 1e-9);
  c.state().photo = blank_photo(1000, 800);
  c.update();
  EXPECT_FALSE(c.state().camera);
  EXPECT_NE(c.state().camera_problem.find("another size"), std::string::npos) << c.state().camera_problem;
  // A file that is not a calibration: the message names it, the calibration goes.
  { std::ofstream(dir / "bad.json") << "{\"width_px\": 10"; }
  c.apply(act::SetText{act::SetText::Field::CameraFile, (dir / "bad.json").string()}, {});
  c.apply(act::LoadCalibration{}, {});
  EXPECT_FALSE(c.state().calibration);
  EXPECT_NE(c.state().message.find("bad.json"), std::string::npos) << c.state().message;
  // An empty field goes back to the lens fields.
  c.state().photo = blank_photo();
  c.apply(act::SetText{act::SetText::Field::CameraFile, ""}, {});
  c.apply(act::LoadCalibration{}, {});
  ASSERT_TRUE(c.state().camera);
  EXPECT_NEAR(c.state().camera->f_px, 9000.0, 1e-9);
}

TEST(NhpController, SolveFindsThePoseThatMadeTheMarkersAndApplyGivesItsFrame) {
  NhpController c;
  using og::app::NhpStep;
  auto done = [&](bool in_nhp = false) { return og::app::nhp_steps_done(c.state(), in_nhp); };
  EXPECT_EQ(og::app::suggested_nhp_step(done()), NhpStep::Photo);
  c.state().photo = blank_photo();
  c.update();
  EXPECT_TRUE(done()[size_t(NhpStep::Photo)]) << "a photograph with its camera";
  EXPECT_EQ(og::app::suggested_nhp_step(done()), NhpStep::Markers);
  const og::HeadAngles pose{-3.0, 5.0, -4.0};  // roll, pitch, yaw (deg)
  c.state().ct_markers = ct_markers();
  c.state().photo_markers = photo_markers(c.state().ct_markers, *c.state().camera, pose);
  EXPECT_EQ(og::app::suggested_nhp_step(done()), NhpStep::Solve);
  c.apply(act::SetStep{NhpStep::Markers}, {});
  EXPECT_EQ(c.state().step, NhpStep::Markers);
  // Nothing to apply before a solve.
  og::app::NhpEffect e = c.apply(act::ApplyToCase{}, {});
  EXPECT_FALSE(e.frame_op);
  EXPECT_NE(c.state().message.find("Solve"), std::string::npos);
  // A job is refused while another runs.
  c.apply(act::Solve{}, {}, /*busy=*/true);
  EXPECT_FALSE(c.state().solution);
  c.apply(act::Solve{}, {});
  ASSERT_TRUE(c.state().solution) << c.state().message;
  EXPECT_EQ(og::app::suggested_nhp_step(done()), NhpStep::Apply);
  EXPECT_TRUE(done(true)[size_t(NhpStep::Apply)]) << "applied once the case's frame is the NHP's";
  for (int i = 0; i < og::app::kNhpStepCount; ++i) EXPECT_STRNE(og::app::nhp_step_name(NhpStep(i)), "");
  const auto& sol = *c.state().solution;
  EXPECT_NEAR(sol.angles.roll_deg, pose.roll_deg, 0.01);
  EXPECT_NEAR(sol.angles.pitch_deg, pose.pitch_deg, 0.01);
  EXPECT_NEAR(sol.angles.yaw_deg, pose.yaw_deg, 0.01);
  EXPECT_LT(sol.refined.rms_px, 0.01);
  for (const auto& pr : sol.correspondence.pairs) EXPECT_EQ(size_t(pr.ct), (size_t(pr.photo) * 3) % 10);

  // Apply needs the CT; then it asks for a `frame nhp` operation whose rotation is the pose's NHP
  // rotation (the simulator's formula, eq. 1 axes), to the 1e-9 it is rounded to.
  e = c.apply(act::ApplyToCase{}, {});
  EXPECT_FALSE(e.frame_op);
  auto volume = std::make_shared<og::Volume>();
  e = c.apply(act::ApplyToCase{}, {volume, std::nullopt});
  ASSERT_TRUE(e.frame_op);
  EXPECT_TRUE(e.frame_op->nhp);
  EXPECT_LT((e.frame_op->R_anat_ct - sol.R_nhp_ct).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((sol.R_nhp_ct - og::nhp::nhp_rotation(pose) * og::R_anat_lps()).cwiseAbs().maxCoeff(), 1e-4);

  // Before / after: the skull in the CT's axes, then in the NHP's.
  e = c.apply(act::ShowSkull{false}, {});
  ASSERT_TRUE(e.view_frame);
  EXPECT_TRUE(e.view_frame->isIdentity());
  EXPECT_FALSE(c.state().view_photo);
  e = c.apply(act::ShowSkull{true}, {});
  ASSERT_TRUE(e.view_frame);
  EXPECT_TRUE(e.view_frame->isApprox(og::view_frame_of(sol.R_nhp_ct)));
  EXPECT_TRUE(c.state().show_after);
  c.apply(act::ShowPhoto{}, {});
  EXPECT_TRUE(c.state().view_photo);

  // The same pairing by hand gives the same pose; fewer than four pairs is refused with a reason.
  const auto pairs = sol.correspondence.pairs;
  c.state().selected_marker = pairs[0].photo;
  c.apply(act::PairSelected{pairs[0].ct}, {});
  EXPECT_TRUE(c.state().use_manual_pairs);
  EXPECT_FALSE(c.state().solution) << "a changed pairing invalidates the solution";
  c.apply(act::Solve{}, {});
  EXPECT_FALSE(c.state().solution);
  EXPECT_NE(c.state().message.find("at least 4"), std::string::npos) << c.state().message;
  for (const auto& pr : pairs) {
    c.state().selected_marker = pr.photo;
    c.apply(act::PairSelected{pr.ct}, {});
  }
  EXPECT_EQ(c.state().manual_pairs.size(), pairs.size());
  c.apply(act::Solve{}, {});
  ASSERT_TRUE(c.state().solution) << c.state().message;
  EXPECT_NEAR(c.state().solution->angles.pitch_deg, pose.pitch_deg, 0.01);
}

TEST(NhpController, EditingTheMarkersKeepsThePairingOnTheSameMarkers) {
  NhpController c;
  c.state().photo = blank_photo();
  c.state().ct_markers = ct_markers();
  // A second touch on a tool's button turns it off.
  c.apply(act::ToggleTool{NhpState::Tool::Add}, {});
  c.apply(act::ToggleTool{NhpState::Tool::Add}, {});
  EXPECT_EQ(c.state().tool, NhpState::Tool::None);
  // Add: the click places a marker, selects it and ends the tool.
  for (double x : {100.0, 200.0, 300.0}) {
    c.apply(act::ToggleTool{NhpState::Tool::Add}, {});
    EXPECT_EQ(c.state().tool, NhpState::Tool::Add);
    c.apply(act::ClickPhoto{{x, 50.0}}, {});
  }
  ASSERT_EQ(c.state().photo_markers.size(), 3u);
  EXPECT_EQ(c.state().tool, NhpState::Tool::None);
  EXPECT_EQ(c.state().selected_marker, 2);
  // A click selects the nearest marker within 30 px, none further away.
  c.apply(act::ClickPhoto{{195.0, 60.0}}, {});
  EXPECT_EQ(c.state().selected_marker, 1);
  c.apply(act::ClickPhoto{{250.0, 50.0}}, {});
  EXPECT_EQ(c.state().selected_marker, -1);
  // Move: the selected marker goes where the next click is.
  c.apply(act::ClickPhoto{{300.0, 50.0}}, {});
  c.apply(act::ToggleTool{NhpState::Tool::Move}, {});
  c.apply(act::ClickPhoto{{310.0, 70.0}}, {});
  EXPECT_TRUE(c.state().photo_markers[2].centre_px.isApprox(Eigen::Vector2d(310, 70)));
  // Pairs: photo 1 = CT 5, photo 3 = CT 7; pairing photo 1 again replaces its pair.
  c.state().selected_marker = 0;
  c.apply(act::PairSelected{3}, {});
  c.apply(act::PairSelected{4}, {});
  c.state().selected_marker = 2;
  c.apply(act::PairSelected{6}, {});
  ASSERT_EQ(c.state().manual_pairs.size(), 2u);
  // Deleting photo marker 2 renumbers photo 3 to 2; deleting CT marker 1 renumbers CT 5 and 7.
  c.state().selected_marker = 1;
  c.apply(act::DeleteSelected{}, {});
  EXPECT_EQ(c.state().photo_markers.size(), 2u);
  c.apply(act::DeleteCtMarker{0}, {});
  EXPECT_EQ(c.state().ct_markers.size(), 9u);
  std::vector<std::pair<int, int>> got;
  for (const auto& pr : c.state().manual_pairs) got.emplace_back(pr.photo, pr.ct);
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, (std::vector<std::pair<int, int>>{{0, 3}, {1, 5}}));
  // Deleting a paired CT marker drops its pair; clearing drops the rest.
  c.apply(act::DeleteCtMarker{3}, {});
  EXPECT_EQ(c.state().manual_pairs.size(), 1u);
  c.apply(act::ClearPairs{}, {});
  EXPECT_TRUE(c.state().manual_pairs.empty());
  // A CT marker at the cursor, and none without one.
  c.apply(act::AddCtMarkerAtCursor{}, {});
  EXPECT_EQ(c.state().ct_markers.size(), 8u);
  EXPECT_NE(c.state().message.find("cursor"), std::string::npos);
  c.apply(act::AddCtMarkerAtCursor{}, {nullptr, Eigen::Vector3f(1, 2, 3)});
  ASSERT_EQ(c.state().ct_markers.size(), 9u);
  EXPECT_TRUE(c.state().ct_markers.back().centre_ct_mm.isApprox(Eigen::Vector3d(1, 2, 3)));
}

TEST(NhpController, AMissingPhotographOrCtSaysWhichAndChangesNothing) {
  NhpController c;
  c.apply(act::LoadPhoto{}, {});
  EXPECT_NE(c.state().message.find("Type the photograph"), std::string::npos) << c.state().message;
  c.apply(act::LoadPhoto{"/nonexistent/photo.png"}, {});
  EXPECT_FALSE(c.state().photo);
  EXPECT_NE(c.state().message.find("/nonexistent/photo.png"), std::string::npos) << c.state().message;
  c.apply(act::Detect{}, {});
  EXPECT_NE(c.state().message.find("photograph"), std::string::npos);
  c.state().photo = blank_photo();
  c.apply(act::Detect{}, {});
  EXPECT_NE(c.state().message.find("CT"), std::string::npos);
  c.apply(act::Solve{}, {});
  EXPECT_FALSE(c.state().solution);
  EXPECT_NE(c.state().message.find("4"), std::string::npos) << c.state().message;
}

}  // namespace
