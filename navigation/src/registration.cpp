// Paired-point registration, TRE prediction and pivot calibration (see registration.h).
#include "navigation/registration.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>

#include "engine/error.h"

namespace og::nav {
namespace {

/// Second singular value of the centred points below this fraction of the first: collinear.
constexpr double kCollinearRatio = 1e-6;
/// First singular value below this fraction of the coordinates' magnitude: coincident.
constexpr double kCoincidentRatio = 1e-9;
/// Smallest/largest singular value of the pivot system below this: rotations do not span.
constexpr double kPivotSpanRatio = 1e-2;

/// Throws unless every coordinate of every point is finite.
void require_finite(const std::vector<Eigen::Vector3d>& points, const char* what) {
  for (std::size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite())
      throw ArgumentError(std::string(what).append(": point ").append(std::to_string(i)).append(" is not finite"));
}

/// Centroid of the points whose mask entry is set.
Eigen::Vector3d centroid(const std::vector<Eigen::Vector3d>& points, const std::vector<bool>& use) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double n = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (use[i]) {
      sum += points[i];
      n += 1.0;
    }
  return sum / n;
}

/// Throws when the used points are coincident or collinear (singular values of the centred set).
void require_spread(const std::vector<Eigen::Vector3d>& points, const std::vector<bool>& use, const char* what) {
  const Eigen::Vector3d c = centroid(points, use);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  double magnitude = 1.0;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (use[i]) {
      const Eigen::Vector3d d = points[i] - c;
      scatter += d * d.transpose();
      magnitude = std::max(magnitude, points[i].cwiseAbs().maxCoeff());
    }
  // Singular values of the centred 3xN point matrix are the square roots of the scatter's eigenvalues.
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter, Eigen::EigenvaluesOnly).eigenvalues();
  const double s0 = std::sqrt(std::max(ev[2], 0.0));
  const double s1 = std::sqrt(std::max(ev[1], 0.0));
  if (s0 <= kCoincidentRatio * magnitude)
    throw ArgumentError(std::string(what).append(": the points coincide"));
  if (s1 <= kCollinearRatio * s0)
    throw ArgumentError(std::string(what).append(": the points are collinear (no rotation is determined)"));
}

/// The fit over the pairs whose mask entry is set; fills every field but excluded_index.
Registration fit(const std::vector<Eigen::Vector3d>& fixed, const std::vector<Eigen::Vector3d>& moving,
                 const std::vector<bool>& use) {
  require_spread(fixed, use, "register_points: fixed_ct_mm");
  require_spread(moving, use, "register_points: moving_tracker_mm");
  const Eigen::Vector3d cf = centroid(fixed, use);
  const Eigen::Vector3d cm = centroid(moving, use);
  Eigen::Matrix3d cross = Eigen::Matrix3d::Zero();  // sum (f - cf)(m - cm)^T
  for (std::size_t i = 0; i < fixed.size(); ++i)
    if (use[i]) cross += (fixed[i] - cf) * (moving[i] - cm).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cross, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) d(2, 2) = -1.0;  // no reflection
  const Eigen::Matrix3d R = svd.matrixU() * d * svd.matrixV().transpose();

  Registration reg;
  reg.T_ct_tracker.linear() = R;
  reg.T_ct_tracker.translation() = cf - R * cm;
  reg.residual_mm.resize(fixed.size());
  double sum_sq = 0.0, n = 0.0, worst = -1.0;
  for (std::size_t i = 0; i < fixed.size(); ++i) {
    const double r = (reg.T_ct_tracker * moving[i] - fixed[i]).norm();
    reg.residual_mm[i] = r;
    if (!use[i]) continue;
    sum_sq += r * r;
    n += 1.0;
    if (r > worst) {
      worst = r;
      reg.worst_index = i;
    }
  }
  reg.fre_rms_mm = std::sqrt(sum_sq / n);
  return reg;
}

/// Throws for mismatched, short or non-finite input; `used` is the number of pairs to be fitted.
void check_pairs(const std::vector<Eigen::Vector3d>& fixed, const std::vector<Eigen::Vector3d>& moving, std::size_t used) {
  if (fixed.size() != moving.size())
    throw ArgumentError(std::string("register_points: ")
                            .append(std::to_string(fixed.size()))
                            .append(" fixed points but ")
                            .append(std::to_string(moving.size()))
                            .append(" moving points"));
  if (used < 3)
    throw ArgumentError(std::string("register_points: needs at least 3 point pairs, got ").append(std::to_string(used)));
  require_finite(fixed, "register_points: fixed_ct_mm");
  require_finite(moving, "register_points: moving_tracker_mm");
}

}  // namespace

Registration register_points(const std::vector<Eigen::Vector3d>& fixed_ct_mm,
                             const std::vector<Eigen::Vector3d>& moving_tracker_mm) {
  check_pairs(fixed_ct_mm, moving_tracker_mm, fixed_ct_mm.size());
  return fit(fixed_ct_mm, moving_tracker_mm, std::vector<bool>(fixed_ct_mm.size(), true));
}

Registration register_points_excluding(const std::vector<Eigen::Vector3d>& fixed_ct_mm,
                                       const std::vector<Eigen::Vector3d>& moving_tracker_mm,
                                       std::size_t excluded_index) {
  if (excluded_index >= fixed_ct_mm.size())
    throw ArgumentError(std::string("register_points_excluding: index ")
                            .append(std::to_string(excluded_index))
                            .append(" is out of range for ")
                            .append(std::to_string(fixed_ct_mm.size()))
                            .append(" pairs"));
  check_pairs(fixed_ct_mm, moving_tracker_mm, fixed_ct_mm.size() - 1);
  std::vector<bool> use(fixed_ct_mm.size(), true);
  use[excluded_index] = false;
  Registration reg = fit(fixed_ct_mm, moving_tracker_mm, use);
  reg.excluded_index = excluded_index;
  return reg;
}

double predicted_tre_mm(const std::vector<Eigen::Vector3d>& fiducials, double fle_rms_mm, const Eigen::Vector3d& target) {
  if (fiducials.size() < 3)
    throw ArgumentError(std::string("predicted_tre_mm: needs at least 3 fiducials, got ").append(std::to_string(fiducials.size())));
  if (!std::isfinite(fle_rms_mm) || fle_rms_mm < 0.0)
    throw ArgumentError("predicted_tre_mm: fle_rms_mm must be finite and not negative");
  if (!target.allFinite()) throw ArgumentError("predicted_tre_mm: the target is not finite");
  require_finite(fiducials, "predicted_tre_mm: fiducials");
  const std::vector<bool> use(fiducials.size(), true);
  require_spread(fiducials, use, "predicted_tre_mm: fiducials");

  const Eigen::Vector3d c = centroid(fiducials, use);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : fiducials) scatter += (p - c) * (p - c).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const double n = static_cast<double>(fiducials.size());
  const Eigen::Vector3d r = target - c;
  double sum = 0.0;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d axis = eig.eigenvectors().col(k);
    double f_sq = 0.0;  // mean squared distance of the fiducials from axis k
    for (const Eigen::Vector3d& p : fiducials) {
      const Eigen::Vector3d q = p - c;
      f_sq += q.squaredNorm() - std::pow(q.dot(axis), 2);
    }
    f_sq /= n;
    const double d_sq = r.squaredNorm() - std::pow(r.dot(axis), 2);
    sum += d_sq / f_sq;
  }
  return fle_rms_mm * std::sqrt((1.0 + sum / 3.0) / n);
}

double NamedRegistration::predicted_tre_mm(const Eigen::Vector3d& target_ct_mm) const {
  return og::nav::predicted_tre_mm(used_ct_mm, fle_rms_mm, target_ct_mm);
}

NamedRegistration register_named(const std::vector<NamedPoint>& fixed_ct, const std::vector<NamedPoint>& moving,
                                 const std::string& exclude, const std::string& fixed_label) {
  auto find = [](const std::vector<NamedPoint>& v, const std::string& name) {
    return std::find_if(v.begin(), v.end(), [&](const NamedPoint& p) { return p.name == name; });
  };
  std::string missing, extra;
  for (const NamedPoint& p : fixed_ct)
    if (find(moving, p.name) == moving.end()) missing.append(missing.empty() ? "" : ", ").append(p.name);
  for (const NamedPoint& p : moving)
    if (find(fixed_ct, p.name) == fixed_ct.end()) extra.append(extra.empty() ? "" : ", ").append(p.name);
  if (!missing.empty() || !extra.empty()) {
    std::string problem = "fiducials do not match " + fixed_label + ":";
    if (!missing.empty()) problem.append(" missing here: ").append(missing).append(extra.empty() ? "" : ";");
    if (!extra.empty()) problem.append(" not in ").append(fixed_label).append(": ").append(extra);
    throw FiducialMismatch(problem);
  }
  NamedRegistration r;
  std::vector<Eigen::Vector3d> fixed, moved;
  std::size_t excluded = Registration::npos;
  for (std::size_t i = 0; i < fixed_ct.size(); ++i) {
    r.names.push_back(fixed_ct[i].name);
    fixed.push_back(fixed_ct[i].p_mm);
    moved.push_back(find(moving, fixed_ct[i].name)->p_mm);
    if (fixed_ct[i].name == exclude) excluded = i;
    else r.used_ct_mm.push_back(fixed_ct[i].p_mm);
  }
  if (!exclude.empty() && excluded == Registration::npos)
    throw ArgumentError(std::string("no fiducial named '").append(exclude).append("' to exclude in ").append(fixed_label));
  if (r.used() < 3)
    throw ArgumentError(std::string("needs at least 3 fiducials for a registration, ").append(std::to_string(r.used())).append(" used"));
  r.fit = excluded == Registration::npos ? register_points(fixed, moved) : register_points_excluding(fixed, moved, excluded);
  r.excluded = excluded == Registration::npos ? "" : exclude;
  const double n = static_cast<double>(r.used());
  r.fle_rms_mm = r.fit.fre_rms_mm * std::sqrt(n / (n - 2.0));
  return r;
}

PivotResult pivot_calibration(const std::vector<Eigen::Isometry3d>& T_tracker_probe) {
  const std::size_t n = T_tracker_probe.size();
  if (n < 3) throw ArgumentError(std::string("pivot_calibration: needs at least 3 poses, got ").append(std::to_string(n)));
  for (std::size_t i = 0; i < n; ++i)
    if (!T_tracker_probe[i].matrix().allFinite())
      throw ArgumentError(std::string("pivot_calibration: pose ").append(std::to_string(i)).append(" is not finite"));

  const Eigen::Index rows = static_cast<Eigen::Index>(3 * n);
  Eigen::MatrixXd A(rows, 6);
  Eigen::VectorXd b(rows);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Index r0 = static_cast<Eigen::Index>(3 * i);
    A.block<3, 3>(r0, 0) = T_tracker_probe[i].linear();
    A.block<3, 3>(r0, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(r0) = -T_tracker_probe[i].translation();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd s = svd.singularValues();
  if (!(s[5] > kPivotSpanRatio * s[0]))
    throw ArgumentError(std::string("pivot_calibration: the probe rotations do not span (smallest/largest singular value ")
                            .append(std::to_string(s[5] / s[0]))
                            .append("); pivot the probe further about two different axes"));
  const Eigen::VectorXd x = svd.solve(b);

  PivotResult res;
  res.tip_probe_mm = x.head<3>();
  res.pivot_tracker_mm = x.tail<3>();
  res.residual_mm.resize(n);
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = (T_tracker_probe[i] * res.tip_probe_mm - res.pivot_tracker_mm).norm();
    res.residual_mm[i] = e;
    sum_sq += e * e;
  }
  res.rms_mm = std::sqrt(sum_sq / static_cast<double>(n));
  return res;
}

}  // namespace og::nav
