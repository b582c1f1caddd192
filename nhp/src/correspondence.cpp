// Correspondence between CT markers and photo markers: P3P hypotheses from CT triples against
// ordered photo triples, scored by projecting every CT marker and matching greedily in a gate.
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "engine/error.h"
#include "nhp/markers.h"

namespace og::nhp {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw og::ArgumentError(what);
}

/// Camera in OpenCV's pixel convention (pixel centres at integers) and the photo centres
/// undistorted into it.
struct Setup {
  cv::Matx33d K;
  double f = 0, cx = 0, cy = 0;
  std::vector<Eigen::Vector2d> uv;     // undistorted photo centres, OpenCV convention
  std::vector<Eigen::Vector3d> X;      // CT centres
  std::vector<Eigen::Vector3d> n;      // CT outward normals (0 = unknown)
};

Setup make_setup(const std::vector<CtMarker>& ct, const std::vector<PhotoMarker>& photo, const CameraModel& cam) {
  require(cam.width_px > 0 && cam.height_px > 0, "match_markers: camera width_px/height_px must be > 0");
  require(std::isfinite(cam.f_px) && cam.f_px > 0, "match_markers: camera f_px must be finite and > 0");
  require(std::isfinite(cam.cx_px) && std::isfinite(cam.cy_px), "match_markers: camera cx_px/cy_px must be finite");
  Setup s;
  s.f = cam.f_px, s.cx = cam.cx_px - 0.5, s.cy = cam.cy_px - 0.5;
  s.K = cv::Matx33d(s.f, 0, s.cx, 0, s.f, s.cy, 0, 0, 1);
  std::vector<cv::Point2d> pts;
  for (const auto& m : photo) {
    require(m.centre_px.allFinite(), "match_markers: photo marker centre not finite");
    pts.emplace_back(m.centre_px.x() - 0.5, m.centre_px.y() - 0.5);
  }
  const bool distorted = std::any_of(cam.distortion.begin(), cam.distortion.end(), [](double d) { return d != 0; });
  if (distorted && !pts.empty()) {
    std::vector<cv::Point2d> und;
    const std::vector<double> dist(cam.distortion.begin(), cam.distortion.end());
    cv::undistortPoints(pts, und, s.K, dist, cv::noArray(), s.K);
    pts = und;
  }
  for (const auto& q : pts) s.uv.emplace_back(q.x, q.y);
  for (const auto& m : ct) {
    require(m.centre_ct_mm.allFinite(), "match_markers: CT marker centre not finite");
    s.X.push_back(m.centre_ct_mm);
    s.n.push_back(m.outward_ct.allFinite() ? m.outward_ct : Eigen::Vector3d::Zero());
  }
  return s;
}

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

Pose from_cv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Matx33d Rm;
  cv::Rodrigues(rvec, Rm);
  Pose p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.R(r, c) = Rm(r, c);
    p.t(r) = tvec.at<double>(r);
  }
  return p;
}

/// A scored assignment: photo index per CT marker (-1 = none).
struct Scored {
  std::vector<int> photo_of;
  int inliers = 0;
  double sse = 0;
  Pose pose;
  double rms() const { return inliers > 0 ? std::sqrt(sse / inliers) : 0.0; }
};

bool better(const Scored& a, const Scored& b) {
  if (a.inliers != b.inliers) return a.inliers > b.inliers;
  return a.sse < b.sse;
}

/// Projects every CT marker and matches greedily, nearest pair first, within the gate.
Scored score_pose(const Setup& s, const Pose& pose, double gate_px) {
  struct Cand {
    double d2;
    int i, j;
  };
  thread_local std::vector<Cand> cand;
  cand.clear();
  const double g2 = gate_px * gate_px;
  for (int i = 0; i < int(s.X.size()); ++i) {
    const Eigen::Vector3d p = pose.R * s.X[size_t(i)] + pose.t;
    if (p.z() <= 0) continue;
    const double u = s.cx + s.f * p.x() / p.z(), v = s.cy + s.f * p.y() / p.z();
    for (int j = 0; j < int(s.uv.size()); ++j) {
      const double du = u - s.uv[size_t(j)].x(), dv = v - s.uv[size_t(j)].y();
      const double d2 = du * du + dv * dv;
      if (d2 <= g2) cand.push_back({d2, i, j});
    }
  }
  std::sort(cand.begin(), cand.end(), [](const Cand& a, const Cand& b) { return a.d2 < b.d2; });
  Scored out;
  out.pose = pose;
  out.photo_of.assign(s.X.size(), -1);
  std::vector<char> used(s.uv.size(), 0);
  for (const auto& c : cand) {
    if (out.photo_of[size_t(c.i)] >= 0 || used[size_t(c.j)]) continue;
    out.photo_of[size_t(c.i)] = c.j;
    used[size_t(c.j)] = 1;
    ++out.inliers;
    out.sse += c.d2;
  }
  return out;
}

/// The pose from the given pairs: EPnP (or the guess) then Levenberg-Marquardt.
Pose solve_pairs(const Setup& s, const std::vector<MarkerPair>& pairs, const Pose* guess) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (const auto& pr : pairs) {
    const auto& X = s.X[size_t(pr.ct)];
    obj.emplace_back(X.x(), X.y(), X.z());
    img.emplace_back(s.uv[size_t(pr.photo)].x(), s.uv[size_t(pr.photo)].y());
  }
  cv::Mat rvec, tvec;
  if (guess) {
    Eigen::AngleAxisd aa(guess->R);
    const Eigen::Vector3d r = aa.angle() * aa.axis();
    rvec = (cv::Mat_<double>(3, 1) << r.x(), r.y(), r.z());
    tvec = (cv::Mat_<double>(3, 1) << guess->t.x(), guess->t.y(), guess->t.z());
  } else {
    cv::solvePnP(obj, img, s.K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_EPNP);
  }
  cv::solvePnP(obj, img, s.K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  return from_cv(rvec, tvec);
}

std::vector<MarkerPair> pairs_of(const Scored& sc) {
  std::vector<MarkerPair> out;
  for (int i = 0; i < int(sc.photo_of.size()); ++i)
    if (sc.photo_of[size_t(i)] >= 0) out.push_back({i, sc.photo_of[size_t(i)]});
  return out;
}

Eigen::Matrix4d to_matrix(const Pose& p) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = p.R;
  T.topRightCorner<3, 1>() = p.t;
  return T;
}

/// 2D cross product of an image triangle (its sign is the orientation).
double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

}  // namespace

Correspondence match_markers(const std::vector<CtMarker>& ct, const std::vector<PhotoMarker>& photo,
                             const CameraModel& camera, const CorrespondenceParams& params) {
  require(ct.size() >= 4, "match_markers: need at least 4 CT markers");
  require(photo.size() >= 4, "match_markers: need at least 4 photo markers");
  require(std::isfinite(params.gate_px) && params.gate_px > 0, "match_markers: gate_px must be > 0");
  require(params.min_inliers >= 4, "match_markers: min_inliers must be >= 4");
  require(params.max_ct_triples >= 1, "match_markers: max_ct_triples must be >= 1");
  const Setup s = make_setup(ct, photo, camera);
  const int n = int(s.X.size()), m = int(s.uv.size());

  // Mean outward normal of all CT markers (the facing prior), when every normal is known.
  Eigen::Vector3d n_all = Eigen::Vector3d::Zero();
  bool prior = params.use_facing_prior;
  for (const auto& v : s.n) {
    if (v.norm() < 0.5) prior = false;
    n_all += v;
  }
  if (prior && n_all.norm() < 1e-6) prior = false;
  if (prior) n_all.normalize();
  Eigen::Vector3d X_mean = Eigen::Vector3d::Zero();
  for (const auto& X : s.X) X_mean += X;
  X_mean /= double(n);

  // CT triples: largest area first, each marker in at most `cap` of them; `side` = which way the
  // triangle must turn in the image (+1 / -1, 0 = either) when the camera sees the outward side.
  struct Triple {
    std::array<int, 3> id;
    double area;
    int side;
  };
  std::vector<Triple> all;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      for (int c = b + 1; c < n; ++c) {
        const Eigen::Vector3d N = (s.X[size_t(b)] - s.X[size_t(a)]).cross(s.X[size_t(c)] - s.X[size_t(a)]);
        const double area = 0.5 * N.norm();
        if (area < 1e-6) continue;
        int side = 0;
        if (prior) {
          const double cosang = N.normalized().dot(n_all);
          // Camera on the N side (N . (C - a) > 0) <=> the image triangle turns negatively
          // (y down): det[a b c] in the camera frame = a . N < 0.
          if (cosang > 0.3) side = -1;
          if (cosang < -0.3) side = +1;
        }
        all.push_back({{a, b, c}, area, side});
      }
  std::sort(all.begin(), all.end(), [](const Triple& x, const Triple& y) { return x.area > y.area; });
  const int cap = std::max(3, (3 * params.max_ct_triples + n - 1) / n + 1);
  std::vector<int> usage(size_t(n), 0);
  std::vector<Triple> chosen;
  for (const auto& t : all) {
    if (int(chosen.size()) >= params.max_ct_triples) break;
    if (std::any_of(t.id.begin(), t.id.end(), [&](int i) { return usage[size_t(i)] >= cap; })) continue;
    chosen.push_back(t);
    for (int i : t.id) ++usage[size_t(i)];
  }

  Correspondence result;
  std::map<std::vector<int>, Scored> best_of;  // best pose per distinct assignment
  std::vector<cv::Point3d> obj(3);
  std::vector<cv::Point2d> img(3);
  std::vector<cv::Mat> rvecs, tvecs;
  static constexpr std::array<std::array<int, 3>, 6> kPerm{{{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {2, 1, 0}, {1, 0, 2}}};
  // Enough seen: after kSettleTriples CT triples, an assignment that pairs all but one of the
  // markers it could (min(n, m)) within 2 px RMS, with no other assignment within 2 pairs of it,
  // is the answer; the remaining triples would only find it again. A near tie (a symmetric
  // layout) keeps the search going to the end, so an ambiguity is never hidden.
  constexpr int kSettleTriples = 6;
  const auto settled = [&]() {
    const Scored* first = nullptr;
    const Scored* second = nullptr;
    for (const auto& kv : best_of) {
      const Scored& sc = kv.second;
      if (!first || better(sc, *first)) {
        second = first;
        first = &sc;
      } else if (!second || better(sc, *second)) {
        second = &sc;
      }
    }
    return first && first->inliers >= std::min(n, m) - 1 && first->rms() < 2.0 &&
           (!second || second->inliers <= first->inliers - 2);
  };
  int triples_done = 0;
  for (const auto& t : chosen) {
    if (triples_done >= kSettleTriples && settled()) break;
    ++triples_done;
    for (int k = 0; k < 3; ++k) {
      const auto& X = s.X[size_t(t.id[size_t(k)])];
      obj[size_t(k)] = cv::Point3d(X.x(), X.y(), X.z());
    }
    for (int a = 0; a < m; ++a)
      for (int b = a + 1; b < m; ++b)
        for (int c = b + 1; c < m; ++c) {
          const std::array<int, 3> uvs{a, b, c};
          for (const auto& perm : kPerm) {
            const std::array<int, 3> q{uvs[size_t(perm[0])], uvs[size_t(perm[1])], uvs[size_t(perm[2])]};
            const double cr = cross2(s.uv[size_t(q[0])], s.uv[size_t(q[1])], s.uv[size_t(q[2])]);
            if (std::abs(cr) < 1e-3) continue;  // collinear in the image
            if (t.side != 0 && (cr > 0 ? 1 : -1) != t.side) continue;
            for (int k = 0; k < 3; ++k) img[size_t(k)] = cv::Point2d(s.uv[size_t(q[size_t(k)])].x(), s.uv[size_t(q[size_t(k)])].y());
            int ns = 0;
            try {
              ns = cv::solveP3P(obj, img, s.K, cv::noArray(), rvecs, tvecs, cv::SOLVEPNP_AP3P);
            } catch (const cv::Exception&) {
              continue;  // degenerate triple
            }
            for (int h = 0; h < ns; ++h) {
              const Pose pose = from_cv(rvecs[size_t(h)], tvecs[size_t(h)]);
              ++result.hypotheses;
              if (prior) {
                const Eigen::Vector3d pm = pose.R * X_mean + pose.t;
                if ((pose.R * n_all).dot(-pm) <= 0) continue;  // the face looks away from the camera
              }
              Scored sc = score_pose(s, pose, params.gate_px);
              if (sc.inliers < params.min_inliers) continue;
              auto it = best_of.find(sc.photo_of);
              if (it == best_of.end())
                best_of.emplace(sc.photo_of, std::move(sc));
              else if (better(sc, it->second))
                it->second = std::move(sc);
            }
          }
        }
  }
  if (best_of.empty()) return result;

  // Refine the best few distinct assignments on all their pairs, re-match, refine again.
  std::vector<Scored> top;
  for (auto& kv : best_of) top.push_back(std::move(kv.second));
  std::sort(top.begin(), top.end(), better);
  if (top.size() > 8) top.resize(8);
  std::map<std::vector<int>, Scored> refined;
  for (const auto& sc0 : top) {
    Scored sc = sc0;
    for (int pass = 0; pass < 2; ++pass) {
      const auto pr = pairs_of(sc);
      if (int(pr.size()) < 4) break;
      const Pose pose = solve_pairs(s, pr, &sc.pose);
      const Scored next = score_pose(s, pose, params.gate_px);
      if (next.inliers < params.min_inliers) break;
      sc = next;
    }
    auto it = refined.find(sc.photo_of);
    if (it == refined.end())
      refined.emplace(sc.photo_of, sc);
    else if (better(sc, it->second))
      it->second = sc;
  }
  std::vector<Scored> ranked;
  for (auto& kv : refined) ranked.push_back(std::move(kv.second));
  std::sort(ranked.begin(), ranked.end(), better);

  const Scored& best = ranked.front();
  result.found = true;
  result.pairs = pairs_of(best);
  result.T_cam_ct = to_matrix(best.pose);
  result.rms_px = best.rms();
  if (ranked.size() > 1) {
    const Scored& second = ranked[1];
    result.second_inliers = second.inliers;
    result.second_rms_px = second.rms();
    result.ambiguous = second.inliers == best.inliers &&
                       second.rms() <= params.ambiguity_rms_ratio * best.rms() + params.ambiguity_rms_floor_px;
  }
  return result;
}

Correspondence match_markers_manual(const std::vector<CtMarker>& ct, const std::vector<PhotoMarker>& photo,
                                    const CameraModel& camera, const std::vector<MarkerPair>& pairs) {
  require(pairs.size() >= 4, "match_markers_manual: need at least 4 pairs");
  const Setup s = make_setup(ct, photo, camera);
  std::vector<char> ct_used(ct.size(), 0), ph_used(photo.size(), 0);
  for (const auto& p : pairs) {
    require(p.ct >= 0 && p.ct < int(ct.size()), "match_markers_manual: CT index out of range");
    require(p.photo >= 0 && p.photo < int(photo.size()), "match_markers_manual: photo index out of range");
    require(!ct_used[size_t(p.ct)] && !ph_used[size_t(p.photo)], "match_markers_manual: a marker is paired twice");
    ct_used[size_t(p.ct)] = ph_used[size_t(p.photo)] = 1;
  }
  const Pose pose = solve_pairs(s, pairs, nullptr);
  Correspondence r;
  r.found = true;
  r.pairs = pairs;
  std::sort(r.pairs.begin(), r.pairs.end(), [](const MarkerPair& a, const MarkerPair& b) { return a.ct < b.ct; });
  r.T_cam_ct = to_matrix(pose);
  double sse = 0;
  for (const auto& p : r.pairs) {
    const Eigen::Vector3d q = pose.R * s.X[size_t(p.ct)] + pose.t;
    const Eigen::Vector2d uv(s.cx + s.f * q.x() / q.z(), s.cy + s.f * q.y() / q.z());
    sse += (uv - s.uv[size_t(p.photo)]).squaredNorm();
  }
  r.rms_px = std::sqrt(sse / double(r.pairs.size()));
  r.hypotheses = 1;
  return r;
}

}  // namespace og::nhp
