// Marker detection in the photo (OpenCV top-hat, components, weighted centroid) and in the CT
// (threshold, 26-connected components, moments, weighted centroid).
#include "nhp/markers.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "engine/error.h"

namespace og::nhp {
namespace {

constexpr double kPi = std::numbers::pi;

void require(bool ok, const char* what) {
  if (!ok) throw og::ArgumentError(std::string(what));
}

/// "Whiteness" of an RGB pixel: min(R, G, B) - (max - min) / 2. Ceramic markers are white and
/// neutral; skin is saturated. The shaded side of a sphere can be darker than the skin in plain
/// grey, but it stays neutral, so on this image the whole sphere stands out from the skin and its
/// silhouette, not its highlight, gives the centre.
inline float whiteness(const uint8_t* px) {
  const int lo = std::min({px[0], px[1], px[2]}), hi = std::max({px[0], px[1], px[2]});
  return float(lo) - 0.5f * float(hi - lo);
}

/// A marker's silhouette is full where its contrast over the background passes this fraction of
/// its peak (so that shading across the sphere does not pull the centre), partial on the rim:
/// the centroid's weights and the disc fit's data alike.
constexpr double kSilhouetteFraction = 0.35;

void check_photo(const og::Image& photo) {
  require(!photo.empty(), "detect_photo_markers: empty photo");
  require(photo.rgba.size() == size_t(photo.width) * size_t(photo.height) * 4,
          "detect_photo_markers: photo.rgba size does not match width * height * 4");
}

/// The whiteness image in 8 bits (clamped at 0: saturated colours are not white), for the top-hat
/// and the components only: 8-bit morphology runs 16 pixels a vector. The centres are computed
/// on the exact float whiteness (PhotoWindow).
cv::Mat whiteness_u8(const og::Image& photo) {
  cv::Mat out(photo.height, photo.width, CV_8U);
  const uint8_t* px = photo.rgba.data();
  for (int y = 0; y < photo.height; ++y) {
    uint8_t* row = out.ptr<uint8_t>(y);
    for (int x = 0; x < photo.width; ++x, px += 4) row[x] = uint8_t(std::max(0, int(whiteness(px))));  // at most 255
  }
  return out;
}

/// The float whiteness of a window of the photo (pixel indices x0..x0+w-1, y0..y0+h-1).
struct PhotoWindow {
  int x0 = 0, y0 = 0, w = 0, h = 0;
  std::vector<float> v;
  PhotoWindow(const og::Image& photo, int xa, int ya, int xb, int yb) : x0(xa), y0(ya), w(xb - xa + 1), h(yb - ya + 1) {
    v.resize(size_t(w) * size_t(h));
    for (int y = 0; y < h; ++y) {
      const uint8_t* px = photo.rgba.data() + (size_t(y0 + y) * size_t(photo.width) + size_t(x0)) * 4;
      for (int x = 0; x < w; ++x, px += 4) v[size_t(y) * size_t(w) + size_t(x)] = whiteness(px);
    }
  }
  float at(int x, int y) const { return v[size_t(y - y0) * size_t(w) + size_t(x - x0)]; }
};

/// Least-squares fit of the imaged disc (the ellipse a sphere projects to) to a marker's
/// silhouette s(x, y) = clamp(c / (kSilhouetteFraction peak), 0, 1), c the whiteness over the background plane:
///   s_model = 1 / (1 + exp(-k (1 - rho))),  rho^2 = p dx^2 + 2 q dx dy + r dy^2,
/// dx, dy from the centre (cx, cy); k is the edge's sharpness (radius / blur). Gauss-Newton
/// (Levenberg-Marquardt damped) on (cx, cy, p, q, r, k) over the pixels within 4 px of the edge,
/// where the centre is decided; the residual is the RMS of s - s_model over the disc and that band.
struct EllipseFit {
  double cx = 0, cy = 0;         ///< pixel-index coordinates (centre of pixel (x, y) is (x, y))
  double residual = 1;           ///< RMS of the silhouette's misfit (fraction of the contrast)
  double centre_sd_px = 0;       ///< per-axis RMS SD of the centre, sigma^2 (J^T J)^-1
  double semi_major_px = 0, semi_minor_px = 0;
  bool converged = false;
};

EllipseFit fit_silhouette(const PhotoWindow& win, const std::vector<float>& sil, double cx, double cy, double radius_px) {
  EllipseFit f;
  Eigen::Matrix<double, 6, 1> x;
  x << cx, cy, 1.0 / (radius_px * radius_px), 0.0, 1.0 / (radius_px * radius_px), radius_px / 0.7;
  const auto residuals = [&](const Eigen::Matrix<double, 6, 1>& par, Eigen::Matrix<double, 6, 6>* jtj, Eigen::Matrix<double, 6, 1>* jtr,
                             double* band_ss, int* band_n, double* all_ss, int* all_n) {
    const double band_rho = 4.0 / radius_px;
    double ss = 0, ssa = 0;
    int n = 0, na = 0;
    for (int yy = 0; yy < win.h; ++yy)
      for (int xx = 0; xx < win.w; ++xx) {
        const double dx = win.x0 + xx - par(0), dy = win.y0 + yy - par(1);
        const double Q = par(2) * dx * dx + 2 * par(3) * dx * dy + par(4) * dy * dy;
        if (!(Q > 1e-12)) continue;
        const double rho = std::sqrt(Q);
        if (rho > 1 + band_rho) continue;
        const double z = par(5) * (1 - rho);
        const double m = 1.0 / (1.0 + std::exp(-z));
        const double e = double(sil[size_t(yy) * size_t(win.w) + size_t(xx)]) - m;
        ssa += e * e, ++na;
        if (rho < 1 - band_rho) continue;
        ss += e * e, ++n;
        if (jtj) {
          const double dm = m * (1 - m), dm_drho = -par(5) * dm;
          Eigen::Matrix<double, 6, 1> J;
          J << dm_drho * -(par(2) * dx + par(3) * dy) / rho, dm_drho * -(par(3) * dx + par(4) * dy) / rho,
              dm_drho * dx * dx / (2 * rho), dm_drho * dx * dy / rho, dm_drho * dy * dy / (2 * rho), (1 - rho) * dm;
          *jtj += J * J.transpose();
          *jtr += J * e;
        }
      }
    if (band_ss) *band_ss = ss, *band_n = n;
    if (all_ss) *all_ss = ssa, *all_n = na;
  };
  double lambda = 1e-3;
  Eigen::Matrix<double, 6, 6> jtj;
  Eigen::Matrix<double, 6, 1> jtr;
  double ss = 0, ssa = 0;
  int n = 0, na = 0;
  for (int it = 0; it < 30; ++it) {
    jtj.setZero(), jtr.setZero();
    residuals(x, &jtj, &jtr, &ss, &n, nullptr, nullptr);
    if (n < 12) return f;
    Eigen::Matrix<double, 6, 6> A = jtj;
    A.diagonal() *= 1 + lambda;
    const Eigen::Matrix<double, 6, 1> step = A.ldlt().solve(jtr);
    if (!step.allFinite()) return f;
    Eigen::Matrix<double, 6, 1> trial = x + step;
    double ss_t = 0;
    int n_t = 0;
    const bool valid = trial(2) > 0 && trial(4) > 0 && trial(2) * trial(4) > trial(3) * trial(3) && trial(5) > 0;
    if (valid) residuals(trial, nullptr, nullptr, &ss_t, &n_t, nullptr, nullptr);
    if (valid && n_t >= 12 && ss_t / n_t <= ss / n) {
      x = trial, lambda = std::max(1e-7, lambda / 3);
      if (step.head<2>().norm() < 1e-5) {
        f.converged = true;
        break;
      }
    } else {
      lambda *= 8;
      if (lambda > 1e6) break;
    }
  }
  jtj.setZero(), jtr.setZero();
  residuals(x, &jtj, &jtr, &ss, &n, &ssa, &na);
  f.cx = x(0), f.cy = x(1);
  f.residual = na > 0 ? std::sqrt(ssa / na) : 1;
  const Eigen::Matrix<double, 6, 6> cov = (ss / std::max(1, n - 6)) * jtj.ldlt().solve(Eigen::Matrix<double, 6, 6>::Identity());
  f.centre_sd_px = std::sqrt(std::max(0.0, 0.5 * (cov(0, 0) + cov(1, 1))));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es((Eigen::Matrix2d() << x(2), x(3), x(3), x(4)).finished());
  f.semi_major_px = 1 / std::sqrt(std::max(1e-12, es.eigenvalues()(0)));
  f.semi_minor_px = 1 / std::sqrt(std::max(1e-12, es.eigenvalues()(1)));
  // Converged also when the damping ran out at the minimum (no step lowers the misfit).
  if (!f.converged) f.converged = std::isfinite(f.cx) && std::isfinite(f.cy) && jtr.norm() < 1e-3 * std::max(1.0, ss);
  return f;
}

}  // namespace

std::vector<PhotoMarker> detect_photo_markers(const og::Image& photo, const PhotoMarkerParams& p) {
  require(std::isfinite(p.min_radius_px) && p.min_radius_px > 0, "detect_photo_markers: min_radius_px must be > 0");
  require(std::isfinite(p.max_radius_px) && p.max_radius_px >= p.min_radius_px,
          "detect_photo_markers: max_radius_px must be >= min_radius_px");
  require(std::isfinite(p.min_contrast_gray) && p.min_contrast_gray > 0,
          "detect_photo_markers: min_contrast_gray must be > 0");
  require(std::isfinite(p.max_residual_fraction) && p.max_residual_fraction > 0,
          "detect_photo_markers: max_residual_fraction must be > 0");
  check_photo(photo);
  const cv::Mat gray = whiteness_u8(photo);

  // White top-hat: the opening with a square wider than any marker removes the markers (and keeps
  // large bright areas, which therefore vanish from the top-hat). A square is separable, so its
  // cost grows slowly with its size.
  const int k = 2 * int(std::ceil(p.max_radius_px)) + 3;
  cv::Mat tophat;
  cv::morphologyEx(gray, tophat, cv::MORPH_TOPHAT, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  cv::Mat binary = tophat > p.min_contrast_gray;
  cv::Mat labels, stats, centroids;
  // Spaghetti labelling (Bolelli et al. 2019): a third of the default's time on a photograph whose
  // skin texture leaves about 10^5 tiny components.
  const int n = cv::connectedComponentsWithStats(binary, labels, stats, centroids, 8, CV_32S, cv::CCL_BOLELLI);

  const double min_area = 0.5 * kPi * p.min_radius_px * p.min_radius_px;
  const double max_area = 1.5 * kPi * p.max_radius_px * p.max_radius_px;
  std::vector<PhotoMarker> out;
  for (int l = 1; l < n; ++l) {
    const int area = stats.at<int>(l, cv::CC_STAT_AREA);
    if (area < min_area || area > max_area) continue;
    const int x0 = stats.at<int>(l, cv::CC_STAT_LEFT), y0 = stats.at<int>(l, cv::CC_STAT_TOP);
    const int bw = stats.at<int>(l, cv::CC_STAT_WIDTH), bh = stats.at<int>(l, cv::CC_STAT_HEIGHT);
    // Shape from the second moments of the thresholded blob.
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    for (int y = y0; y < y0 + bh; ++y)
      for (int x = x0; x < x0 + bw; ++x)
        if (labels.at<int>(y, x) == l) {
          sx += x, sy += y, sxx += double(x) * x, syy += double(y) * y, sxy += double(x) * y;
        }
    const double a = area;
    const double mx = sx / a, my = sy / a;
    const double cxx = sxx / a - mx * mx, cyy = syy / a - my * my, cxy = sxy / a - mx * my;
    const double tr = cxx + cyy, disc = std::sqrt(std::max(0.0, (cxx - cyy) * (cxx - cyy) / 4 + cxy * cxy));
    const double l1 = tr / 2 + disc, l2 = std::max(1e-12, tr / 2 - disc);
    const double roundness = std::sqrt(l2 / l1);
    if (roundness < p.min_roundness) continue;
    // A uniform disc of radius R has variance R^2/4 per axis (+1/12 from the pixel grid).
    const double r_moment = 2.0 * std::sqrt(std::max(1e-12, std::sqrt(l1 * l2) - 1.0 / 12.0));
    const double fill = a / (kPi * r_moment * r_moment);
    if (fill < p.min_fill || fill > 1.0 / p.min_fill) continue;
    if (r_moment > 1.5 * p.max_radius_px) continue;

    // The window around the blob, on the exact (float) whiteness; too close to the border for an
    // unbiased centre, the blob is left out.
    const double rw = r_moment + 3.0;
    const int margin = int(std::ceil(rw + 6));
    const int xa = int(std::floor(mx)) - margin, xb = int(std::ceil(mx)) + margin;
    const int ya = int(std::floor(my)) - margin, yb = int(std::ceil(my)) + margin;
    if (xa < 0 || ya < 0 || xb >= photo.width || yb >= photo.height) continue;
    const PhotoWindow win(photo, xa, ya, xb, yb);

    // Start: weighted centroid of (whiteness - local background plane) over a disc, iterated.
    double cx = mx, cy = my, contrast = 0, prev_peak = 0;
    Eigen::Vector3d plane = Eigen::Vector3d::Zero();
    bool ok = true;
    for (int it = 0; it < 5 && ok; ++it) {
      const int wxa = int(std::floor(cx - rw - 3)), wxb = int(std::ceil(cx + rw + 3));
      const int wya = int(std::floor(cy - rw - 3)), wyb = int(std::ceil(cy + rw + 3));
      if (wxa < xa || wya < ya || wxb > xb || wyb > yb) {
        ok = false;  // the centroid wandered off its blob
        break;
      }
      // Local background: a plane fitted (least squares) to the ring just outside the disc, so
      // that shading gradients across the marker do not pull the centre.
      Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
      Eigen::Vector3d atb = Eigen::Vector3d::Zero();
      for (int y = wya; y <= wyb; ++y)
        for (int x = wxa; x <= wxb; ++x) {
          const double d = std::hypot(x - cx, y - cy);
          if (d <= rw || d > rw + 2.5) continue;
          const Eigen::Vector3d row(1.0, x - cx, y - cy);
          ata += row * row.transpose();
          atb += row * double(win.at(x, y));
        }
      plane = ata.ldlt().solve(atb);
      double sw = 0, swx = 0, swy = 0, peak = 0;
      for (int y = wya; y <= wyb; ++y)
        for (int x = wxa; x <= wxb; ++x) {
          if (std::hypot(x - cx, y - cy) > rw) continue;
          const double bg = plane(0) + plane(1) * (x - cx) + plane(2) * (y - cy);
          const double c = double(win.at(x, y)) - bg;
          peak = std::max(peak, c);
          // Silhouette weight: full inside the marker (above 35 % of its peak contrast, so
          // shading across the sphere does not pull the centre), partial on the anti-aliased rim.
          const double w = prev_peak > 0 ? std::clamp(c / (kSilhouetteFraction * prev_peak), 0.0, 1.0) : std::max(0.0, c);
          sw += w, swx += w * x, swy += w * y;
        }
      if (sw <= 0) {
        ok = false;
        break;
      }
      // The plane is centred on the centre it was fitted around; keep it in window coordinates.
      plane(0) -= plane(1) * cx + plane(2) * cy;
      prev_peak = peak;
      cx = swx / sw, cy = swy / sw, contrast = peak;
    }
    if (!ok || contrast < p.min_contrast_gray) continue;

    // The imaged disc fitted to the silhouette (fit_silhouette), on the last background plane.
    std::vector<float> sil(win.v.size());
    for (int y = 0; y < win.h; ++y)
      for (int x = 0; x < win.w; ++x) {
        const double bg = plane(0) + plane(1) * (win.x0 + x) + plane(2) * (win.y0 + y);
        const double c = double(win.v[size_t(y) * size_t(win.w) + size_t(x)]) - bg;
        sil[size_t(y) * size_t(win.w) + size_t(x)] = float(std::clamp(c / (kSilhouetteFraction * contrast), 0.0, 1.0));
      }
    const EllipseFit fit = fit_silhouette(win, sil, cx, cy, r_moment);
    if (!fit.converged || (Eigen::Vector2d(fit.cx, fit.cy) - Eigen::Vector2d(cx, cy)).norm() > 0.5 * r_moment) continue;
    if (fit.residual > p.max_residual_fraction) continue;
    PhotoMarker m;
    m.centre_px = {fit.cx + 0.5, fit.cy + 0.5};  // pixel index -> camera.h convention (centres at +0.5)
    m.centroid_px = {cx + 0.5, cy + 0.5};
    m.radius_px = std::sqrt(fit.semi_major_px * fit.semi_minor_px);
    m.semi_axes_px = {fit.semi_major_px, fit.semi_minor_px};
    m.contrast_gray = contrast;
    m.fit_residual_fraction = fit.residual;
    m.centre_sd_px = fit.centre_sd_px;
    const double fill_score = std::min(fill, 1.0 / fill);
    m.score = std::clamp(roundness * fill_score * contrast / (contrast + p.min_contrast_gray), 0.0, 1.0);
    out.push_back(m);
  }
  std::stable_sort(out.begin(), out.end(), [](const PhotoMarker& a, const PhotoMarker& b) { return a.score > b.score; });
  return out;
}

std::vector<CtMarker> detect_ct_markers(const og::Volume& ct, const CtMarkerParams& p, std::vector<RejectedCtMarker>* rejected) {
  ct.validate();
  require(std::isfinite(p.threshold_hu), "detect_ct_markers: threshold_hu must be finite");
  require(std::isfinite(p.min_diameter_mm) && p.min_diameter_mm > 0, "detect_ct_markers: min_diameter_mm must be > 0");
  require(std::isfinite(p.max_diameter_mm) && p.max_diameter_mm >= p.min_diameter_mm,
          "detect_ct_markers: max_diameter_mm must be >= min_diameter_mm");
  require(std::isfinite(p.skin_distance_mm) && p.skin_distance_mm >= 0, "detect_ct_markers: skin_distance_mm must be >= 0");
  const int nx = ct.dims[0], ny = ct.dims[1], nz = ct.dims[2];
  const Eigen::Matrix4d T = ct.T_ct_ijk();
  const Eigen::Matrix3d A = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d o = T.topRightCorner<3, 1>();
  const double voxel_mm3 = ct.spacing_mm.prod();
  const double min_vol = 0.5 * kPi / 6 * std::pow(p.min_diameter_mm, 3);
  const double max_vol = 1.5 * kPi / 6 * std::pow(p.max_diameter_mm, 3);
  const double min_spacing = ct.spacing_mm.minCoeff();
  const int pad = 2 + int(std::ceil((p.skin_distance_mm + 0.5 * p.max_diameter_mm) / min_spacing));

  std::vector<uint8_t> seen(ct.voxel_count(), 0);
  std::vector<size_t> stack, comp;
  std::vector<CtMarker> out;
  const auto thr = p.threshold_hu;
  for (size_t start = 0; start < ct.voxels.size(); ++start) {
    if (seen[start] || double(ct.voxels[start]) < thr) continue;
    // 26-connected component by depth-first flood fill.
    comp.clear();
    stack.assign(1, start);
    seen[start] = 1;
    while (!stack.empty()) {
      const size_t id = stack.back();
      stack.pop_back();
      comp.push_back(id);
      const int i = int(id % size_t(nx)), j = int((id / size_t(nx)) % size_t(ny)), kk = int(id / (size_t(nx) * size_t(ny)));
      for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int a = i + di, b = j + dj, c = kk + dk;
            if (a < 0 || b < 0 || c < 0 || a >= nx || b >= ny || c >= nz) continue;
            const size_t q = ct.index(a, b, c);
            if (seen[q] || double(ct.voxels[q]) < thr) continue;
            seen[q] = 1;
            stack.push_back(q);
          }
    }
    const double vol = double(comp.size()) * voxel_mm3;
    if (vol < min_vol || vol > max_vol) continue;

    // Shape: principal variances of the thresholded voxels (mm).
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
    std::array<int, 3> lo{nx, ny, nz}, hi{-1, -1, -1};
    for (const size_t id : comp) {
      const std::array<int, 3> ijk{int(id % size_t(nx)), int((id / size_t(nx)) % size_t(ny)), int(id / (size_t(nx) * size_t(ny)))};
      for (int d = 0; d < 3; ++d) lo[size_t(d)] = std::min(lo[size_t(d)], ijk[size_t(d)]), hi[size_t(d)] = std::max(hi[size_t(d)], ijk[size_t(d)]);
      const Eigen::Vector3d q = A * Eigen::Vector3d(ijk[0], ijk[1], ijk[2]);
      mean += q;
      second += q * q.transpose();
    }
    // A sphere cut by the scan's edge has its centroid pulled inward: not localisable.
    if (lo[0] == 0 || lo[1] == 0 || lo[2] == 0 || hi[0] == nx - 1 || hi[1] == ny - 1 || hi[2] == nz - 1) continue;
    const double cnt = double(comp.size());
    mean /= cnt;
    // The voxels' own extent (a uniform over each voxel: spacing^2 / 12 along each of its axes)
    // taken out, per axis: thick slices are not round at all otherwise.
    const Eigen::Matrix3d grid_cov = ct.direction * (ct.spacing_mm.array().square() / 12.0).matrix().asDiagonal() * ct.direction.transpose();
    const Eigen::Matrix3d cov = second / cnt - mean * mean.transpose() - grid_cov;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d lam = es.eigenvalues().array().max(1e-12).matrix();
    double roundness = std::sqrt(lam.minCoeff() / lam.maxCoeff());
    // A marker a few voxels across (3 mm in 1.5 mm slices, 4 mm in 3 mm slices) has no measurable
    // shape: its voxels are the partial-volume pattern of the grid, not of the sphere. Below
    // kShapeVoxels, or under 3 voxels along an axis, the size and the skin decide alone (and the
    // score says the shape was not measured), and the radius is the volume's.
    constexpr size_t kShapeVoxels = 27;
    const bool thin = hi[0] - lo[0] < 2 || hi[1] - lo[1] < 2 || hi[2] - lo[2] < 2;
    const bool shaped = comp.size() >= kShapeVoxels && !thin;
    // A uniform ball of radius R has variance R^2/5 along every axis.
    const double r_moment = shaped ? std::sqrt(5.0 * std::cbrt(lam.prod())) : std::cbrt(3.0 * vol / (4.0 * kPi));
    double fill = vol / (4.0 / 3.0 * kPi * r_moment * r_moment * r_moment);
    if (shaped) {
      if (roundness < p.min_roundness) continue;
      if (fill < p.min_fill || fill > 1.0 / p.min_fill) continue;
    } else {
      roundness = std::min(roundness, 0.5);
      fill = 1.0;
    }

    // Local box around the component: grown mask (2 voxels, catches the partial-volume rim),
    // weighted centroid, then the air nearby.
    std::array<int, 3> b0{}, b1{};
    for (size_t d = 0; d < 3; ++d) b0[d] = std::max(0, lo[d] - pad), b1[d] = std::min(ct.dims[d] - 1, hi[d] + pad);
    const int lx = b1[0] - b0[0] + 1, ly = b1[1] - b0[1] + 1, lz = b1[2] - b0[2] + 1;
    auto lidx = [&](int i, int j, int kk) { return (size_t(kk - b0[2]) * size_t(ly) + size_t(j - b0[1])) * size_t(lx) + size_t(i - b0[0]); };
    std::vector<uint8_t> mask(size_t(lx) * size_t(ly) * size_t(lz), 0);
    for (const size_t id : comp)
      mask[lidx(int(id % size_t(nx)), int((id / size_t(nx)) % size_t(ny)), int(id / (size_t(nx) * size_t(ny))))] = 1;
    for (uint8_t grow = 2; grow <= 3; ++grow) {
      const uint8_t prev = uint8_t(grow - 1);
      for (int kk = b0[2]; kk <= b1[2]; ++kk)
        for (int j = b0[1]; j <= b1[1]; ++j)
          for (int i = b0[0]; i <= b1[0]; ++i) {
            if (mask[lidx(i, j, kk)]) continue;
            bool touch = false;
            for (int dk = -1; dk <= 1 && !touch; ++dk)
              for (int dj = -1; dj <= 1 && !touch; ++dj)
                for (int di = -1; di <= 1 && !touch; ++di) {
                  const int a = i + di, b = j + dj, c = kk + dk;
                  if (a < b0[0] || b < b0[1] || c < b0[2] || a > b1[0] || b > b1[1] || c > b1[2]) continue;
                  const uint8_t m = mask[lidx(a, b, c)];
                  touch = m != 0 && m <= prev;
                }
            if (touch) mask[lidx(i, j, kk)] = grow;
          }
    }
    double sw = 0;
    Eigen::Vector3d swp = Eigen::Vector3d::Zero();
    for (int kk = b0[2]; kk <= b1[2]; ++kk)
      for (int j = b0[1]; j <= b1[1]; ++j)
        for (int i = b0[0]; i <= b1[0]; ++i) {
          if (!mask[lidx(i, j, kk)]) continue;
          const double w = std::max(0.0, double(ct.at(i, j, kk)) - p.weight_floor_hu);
          sw += w;
          swp += w * Eigen::Vector3d(i, j, kk);
        }
    if (sw <= 0) continue;
    const Eigen::Vector3d c_ijk = swp / sw;
    const Eigen::Vector3d centre = A * c_ijk + o;

    const double reach = r_moment + p.skin_distance_mm;
    Eigen::Vector3d air_sum = Eigen::Vector3d::Zero();
    int air_n = 0;
    for (int kk = b0[2]; kk <= b1[2]; ++kk)
      for (int j = b0[1]; j <= b1[1]; ++j)
        for (int i = b0[0]; i <= b1[0]; ++i) {
          if (double(ct.at(i, j, kk)) >= p.air_hu) continue;
          const Eigen::Vector3d q = A * Eigen::Vector3d(i, j, kk) + o;
          if ((q - centre).norm() > reach) continue;
          air_sum += q;
          ++air_n;
        }
    if (p.require_skin && air_n == 0) continue;
    CtMarker m;
    m.centre_ct_mm = m.centroid_ct_mm = centre;
    if (p.sphere_diameter_mm >= 0) {
      const CtSphereFit fit = fit_ct_marker(ct, centre, p.sphere_diameter_mm, 1.0, p.max_residual_fraction);
      const bool size_ok = p.sphere_diameter_mm > 0 ||
                           (2 * fit.radius_mm >= 0.8 * p.min_diameter_mm && 2 * fit.radius_mm <= 1.2 * p.max_diameter_mm);
      if (!fit.ok() || !size_ok) {
        if (rejected) {
          char why[160];
          std::snprintf(why, sizeof why, "fitted diameter %.2f mm outside %.1f..%.1f mm", 2 * fit.radius_mm, p.min_diameter_mm,
                        p.max_diameter_mm);
          rejected->push_back({centre, fit.ok() ? std::string(why) : fit.problem});
        }
        continue;
      }
      m.centre_ct_mm = fit.centre_ct_mm;
      m.fit_residual_fraction = fit.residual_fraction;
      m.diameter_mm = 2 * fit.radius_mm;
      m.centre_sd_mm = fit.centre_sd_mm;
    }
    if (air_n > 0) {
      const Eigen::Vector3d dir = air_sum / double(air_n) - centre;
      if (dir.norm() > 1e-9) m.outward_ct = dir.normalized();
    }
    m.volume_mm3 = vol;
    m.score = std::clamp(roundness * std::min(fill, 1.0 / fill), 0.0, 1.0);
    out.push_back(m);
  }
  std::stable_sort(out.begin(), out.end(), [](const CtMarker& a, const CtMarker& b) { return a.score > b.score; });
  return out;
}

// ---------------------------------------------------------------------------------------------
// The sphere fit (markers.h, CtSphereFit)

CtSphereFit fit_ct_marker(const og::Volume& ct, const Eigen::Vector3d& start, double diameter_mm, double max_move_mm,
                          double max_residual_fraction) {
  ct.validate();
  require(start.allFinite() && std::isfinite(diameter_mm) && diameter_mm >= 0 && std::isfinite(max_move_mm) &&
              max_move_mm > 0 && std::isfinite(max_residual_fraction),
          "fit_ct_marker: the start, diameter, move and residual limits must be finite (diameter >= 0)");
  const bool fit_radius = diameter_mm == 0;
  const Eigen::Matrix4d T = ct.T_ct_ijk();
  const Eigen::Matrix3d A = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d o = T.topRightCorner<3, 1>();
  const Eigen::Matrix3d ijk_from_ct = ct.spacing_mm.cwiseInverse().asDiagonal() * ct.direction.transpose();
  const double s_max = ct.spacing_mm.maxCoeff();
  const double shell = 1.5 * s_max;  // beyond radius + this, the marker adds nothing to a voxel
  // Sub-samples of a voxel, about 0.25 mm apart along each of its axes (3 to 16 per axis: a 3 mm
  // slice gets 12), and the smooth edge: half the widest sub-sample spacing, so that the sum of the
  // sub-samples' edges is smooth in the centre.
  std::array<int, 3> ns{};
  double widest = 0;
  for (int a = 0; a < 3; ++a) {
    ns[size_t(a)] = std::clamp(int(std::ceil(ct.spacing_mm[a] / 0.25)), 3, 16);
    widest = std::max(widest, ct.spacing_mm[a] / ns[size_t(a)]);
  }
  const double tau = 0.5 * widest;
  std::vector<Eigen::Vector3d> sub;
  for (int a = 0; a < ns[2]; ++a)
    for (int b = 0; b < ns[1]; ++b)
      for (int c = 0; c < ns[0]; ++c)
        sub.push_back(A * Eigen::Vector3d((c + 0.5) / ns[0] - 0.5, (b + 0.5) / ns[1] - 0.5, (a + 0.5) / ns[2] - 0.5));

  CtSphereFit r;
  Eigen::Vector3d c = start;
  // The start radius: given, else from the voxels over half way between the background and the
  // peak (a sphere's half-value surface is its own).
  double R = 0.5 * diameter_mm;
  // The region: every voxel centre within the largest radius considered + the shell + half a voxel diagonal.
  const double r_max = fit_radius ? 4.0 : R;
  const double reach = r_max + shell + 0.5 * ct.spacing_mm.norm() + max_move_mm;
  std::vector<std::array<int, 3>> vox;
  {
    const Eigen::Vector3d g = ijk_from_ct * (start - ct.origin_mm);
    const Eigen::Vector3d ext = ct.spacing_mm.cwiseInverse() * reach;
    std::array<int, 3> lo{}, hi{};
    for (int a = 0; a < 3; ++a) {
      lo[size_t(a)] = std::max(0, int(std::floor(g[a] - std::abs(ext[a]) - 1)));
      hi[size_t(a)] = std::min(ct.dims[size_t(a)] - 1, int(std::ceil(g[a] + std::abs(ext[a]) + 1)));
    }
    for (int k = lo[2]; k <= hi[2]; ++k)
      for (int j = lo[1]; j <= hi[1]; ++j)
        for (int i = lo[0]; i <= hi[0]; ++i)
          if ((A * Eigen::Vector3d(i, j, k) + o - start).norm() <= reach) vox.push_back({i, j, k});
  }
  if (vox.size() < 8) {
    r.problem = "too close to the scan's edge to fit";
    return r;
  }
  double H = -1e9, B0 = 1e9;
  for (const auto& v : vox) {
    const double x = ct.at(v[0], v[1], v[2]);
    H = std::max(H, x);
    B0 = std::min(B0, x);
  }
  if (fit_radius) {
    double above = 0;
    for (const auto& v : vox)
      if (double(ct.at(v[0], v[1], v[2])) > 0.5 * (H + std::max(B0, -1000.0))) above += 1;
    R = std::cbrt(3.0 * above * ct.spacing_mm.prod() / (4.0 * kPi));
  }

  // The background: air and the skin (or whatever lies beside the marker) as a blurred half-space,
  // B(x) = b0 + (b1 - b0) Phi(w . (x - start) + e), started from the voxels beyond the partial-
  // volume shell: air (< -500 HU) on one side, the rest (up to 300 HU) on the other. Only one kind
  // there: a constant background.
  Eigen::Vector3d sum_air = Eigen::Vector3d::Zero(), sum_other = Eigen::Vector3d::Zero();
  double n_air = 0, n_other = 0, v_air = 0, v_other = 0;
  for (const auto& v : vox) {
    const Eigen::Vector3d x = A * Eigen::Vector3d(v[0], v[1], v[2]) + o;
    if ((x - start).norm() < R + shell) continue;
    const double val = ct.at(v[0], v[1], v[2]);
    if (val < -500) sum_air += x, n_air += 1, v_air += val;
    else if (val <= 300) sum_other += x, n_other += 1, v_other += val;
  }
  const bool two_level = n_air >= 4 && n_other >= 4;
  // Parameters: cx cy cz H [R] b0 [b1 wx wy wz e].
  const int base = fit_radius ? 5 : 4;
  const int np = base + (two_level ? 6 : 1);
  Eigen::VectorXd th = Eigen::VectorXd::Zero(np);
  th.head<3>() = c;
  th(3) = H;
  if (fit_radius) th(4) = R;
  if (two_level) {
    const Eigen::Vector3d ma = sum_air / n_air, mo = sum_other / n_other;
    const Eigen::Vector3d nrm = (mo - ma).normalized();
    th(base) = v_air / n_air;
    th(base + 1) = v_other / n_other;
    th.segment<3>(base + 2) = nrm / s_max;
    th(base + 5) = -nrm.dot(0.5 * (ma + mo) - start) / s_max;
  } else {
    th(base) = n_air + n_other > 0 ? (v_air + v_other) / (n_air + n_other) : B0;
  }
  auto phi = [](double u) { return 0.5 * std::erfc(-u / std::sqrt(2.0)); };
  auto dphi = [](double u) { return std::exp(-0.5 * u * u) / std::sqrt(2.0 * kPi); };
  struct Eval {
    double cost = 0, touched_sq = 0, touched_bg = 0;
    int touched = 0;
    Eigen::MatrixXd JtJ;
    Eigen::VectorXd Jtr;
  };
  auto evaluate = [&](const Eigen::VectorXd& t, bool jac) {
    Eval e;
    e.JtJ = Eigen::MatrixXd::Zero(np, np);
    e.Jtr = Eigen::VectorXd::Zero(np);
    const Eigen::Vector3d cc = t.head<3>();
    const double HH = t(3), RR = fit_radius ? t(4) : R;
    Eigen::VectorXd J(np);
    for (const auto& v : vox) {
      const Eigen::Vector3d x = A * Eigen::Vector3d(v[0], v[1], v[2]) + o;
      const Eigen::Vector3d d = x - cc;
      const double dist = d.norm();
      const double val = ct.at(v[0], v[1], v[2]);
      double Bv = t(base), z = 0, P = 0;
      if (two_level) {
        z = t.segment<3>(base + 2).dot(x - start) + t(base + 5);
        P = phi(z);
        Bv = t(base) + (t(base + 1) - t(base)) * P;
      }
      double f = 0;
      Eigen::Vector3d df_dc = Eigen::Vector3d::Zero();
      double df_dR = 0;
      if (dist < RR + 0.5 * ct.spacing_mm.norm() + 4 * tau) {
        for (const Eigen::Vector3d& sd : sub) {
          const Eigen::Vector3d pc = d + sd;  // sub-sample minus centre
          const double l = pc.norm();
          const double u = (RR - l) / tau;
          f += phi(u);
          if (jac) {
            const double g = dphi(u) / tau;
            if (l > 1e-12) df_dc += g * pc / l;  // d/dc of -(|p - c|) is +(p - c)/|p - c|
            df_dR += g;
          }
        }
        f /= double(sub.size());
        df_dc /= double(sub.size());
        df_dR /= double(sub.size());
      }
      const double model = (1 - f) * Bv + f * HH;
      const double res = val - model;
      e.cost += res * res;
      if (f > 0.02) {
        e.touched_sq += res * res;
        e.touched_bg += Bv;
        ++e.touched;
      }
      if (!jac) continue;
      J.setZero();
      J.head<3>() = (HH - Bv) * df_dc;
      J(3) = f;
      if (fit_radius) J(4) = (HH - Bv) * df_dR;
      if (two_level) {
        const double g = (1 - f) * (t(base + 1) - t(base)) * dphi(z);
        J(base) = (1 - f) * (1 - P);
        J(base + 1) = (1 - f) * P;
        J.segment<3>(base + 2) = g * (x - start);
        J(base + 5) = g;
      } else {
        J(base) = 1 - f;
      }
      e.JtJ += J * J.transpose();
      e.Jtr += J * res;
    }
    return e;
  };

  double lambda = 1e-3;
  Eval cur = evaluate(th, true);
  bool converged = false;
  for (r.iterations = 1; r.iterations <= 60; ++r.iterations) {
    Eigen::MatrixXd M = cur.JtJ;
    for (int a = 0; a < np; ++a) M(a, a) = M(a, a) * (1 + lambda) + 1e-9;
    const Eigen::VectorXd step = M.ldlt().solve(cur.Jtr);
    if (!step.allFinite()) break;
    Eigen::VectorXd t2 = th + step;
    if (fit_radius) t2(4) = std::clamp(t2(4), 0.3, 4.0);
    const Eval next = evaluate(t2, true);
    if (next.cost < cur.cost) {
      th = t2;
      cur = next;
      lambda = std::max(lambda * 0.3, 1e-7);
      if (step.head<3>().norm() < 1e-5 && (!fit_radius || std::abs(step(4)) < 1e-5)) {
        converged = true;
        break;
      }
    } else {
      lambda *= 10;
      if (lambda > 1e6) {
        converged = step.head<3>().norm() < 1e-3;
        break;
      }
    }
  }
  c = th.head<3>();
  H = th(3);
  if (fit_radius) R = th(4);
  {
    const double dof = std::max(1.0, double(vox.size()) - np);
    const Eigen::MatrixXd cov = (cur.cost / dof) * cur.JtJ.completeOrthogonalDecomposition().pseudoInverse();
    r.centre_sd_mm = std::sqrt(std::max(0.0, cov.topLeftCorner<3, 3>().trace() / 3.0));
  }
  r.centre_ct_mm = c;
  r.radius_mm = R;
  r.marker_hu = H;
  r.voxels = cur.touched;
  r.residual_hu = cur.touched ? std::sqrt(cur.touched_sq / cur.touched) : 0;
  const double contrast = cur.touched ? H - cur.touched_bg / cur.touched : 0;
  r.residual_fraction = contrast > 0 ? r.residual_hu / contrast : 1.0;
  char b[200];
  if (!converged) {
    r.problem = "the sphere fit did not converge";
  } else if ((c - start).norm() > max_move_mm) {
    std::snprintf(b, sizeof b, "the sphere fit moved %.2f mm from the centroid (limit %.2f mm)", (c - start).norm(), max_move_mm);
    r.problem = b;
  } else if (!(contrast > 100)) {
    std::snprintf(b, sizeof b, "the sphere stands %.0f HU above its surroundings (needs 100)", contrast);
    r.problem = b;
  } else if (r.residual_fraction > max_residual_fraction) {
    std::snprintf(b, sizeof b, "the sphere fit's residual is %.0f %% of the contrast (limit %.0f %%)", 100 * r.residual_fraction,
                  100 * max_residual_fraction);
    r.problem = b;
  }
  return r;
}

}  // namespace og::nhp
