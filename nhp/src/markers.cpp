// Marker detection in the photo (OpenCV top-hat, components, weighted centroid) and in the CT
// (threshold, 26-connected components, moments, weighted centroid).
#include "nhp/markers.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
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

/// "Whiteness" image (float, about 0..255) of an RGBA8 og::Image: min(R, G, B) - (max - min) / 2.
/// Ceramic markers are white and neutral; skin is saturated. The shaded side of a sphere can be
/// darker than the skin in plain grey, but it stays neutral, so on this image the whole sphere
/// stands out from the skin and its silhouette, not its highlight, gives the centre.
cv::Mat to_gray(const og::Image& photo) {
  require(!photo.empty(), "detect_photo_markers: empty photo");
  require(photo.rgba.size() == size_t(photo.width) * size_t(photo.height) * 4,
          "detect_photo_markers: photo.rgba size does not match width * height * 4");
  cv::Mat out(photo.height, photo.width, CV_32F);
  const uint8_t* px = photo.rgba.data();
  for (int y = 0; y < photo.height; ++y) {
    float* row = out.ptr<float>(y);
    for (int x = 0; x < photo.width; ++x, px += 4) {
      const int lo = std::min({px[0], px[1], px[2]}), hi = std::max({px[0], px[1], px[2]});
      row[x] = float(lo) - 0.5f * float(hi - lo);
    }
  }
  return out;
}

}  // namespace

std::vector<PhotoMarker> detect_photo_markers(const og::Image& photo, const PhotoMarkerParams& p) {
  require(std::isfinite(p.min_radius_px) && p.min_radius_px > 0, "detect_photo_markers: min_radius_px must be > 0");
  require(std::isfinite(p.max_radius_px) && p.max_radius_px >= p.min_radius_px,
          "detect_photo_markers: max_radius_px must be >= min_radius_px");
  require(std::isfinite(p.min_contrast_gray) && p.min_contrast_gray > 0,
          "detect_photo_markers: min_contrast_gray must be > 0");
  const cv::Mat gray = to_gray(photo);

  // White top-hat: the opening with a disc wider than any marker removes the markers (and keeps
  // large bright areas, which therefore vanish from the top-hat).
  const int k = 2 * int(std::ceil(p.max_radius_px)) + 3;
  cv::Mat tophat;
  // A square (separable, fast at any size: 3216 x 2136 px in tens of ms) wider than the marker's
  // diameter removes it as surely as a disc would.
  cv::morphologyEx(gray, tophat, cv::MORPH_TOPHAT, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  cv::Mat binary = tophat > p.min_contrast_gray;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(binary, labels, stats, centroids, 8, CV_32S);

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

    // Sub-pixel centre: weighted centroid of (grey - local background plane) over a disc, iterated.
    const double rw = r_moment + 3.0;
    double cx = mx, cy = my, contrast = 0, prev_peak = 0;
    bool ok = true;
    for (int it = 0; it < 5 && ok; ++it) {
      const int xa = int(std::floor(cx - rw - 3)), xb = int(std::ceil(cx + rw + 3));
      const int ya = int(std::floor(cy - rw - 3)), yb = int(std::ceil(cy + rw + 3));
      if (xa < 0 || ya < 0 || xb >= gray.cols || yb >= gray.rows) {
        ok = false;  // too close to the border for an unbiased centroid
        break;
      }
      // Local background: a plane fitted (least squares) to the grey ring just outside the disc,
      // so that shading gradients across the marker do not pull the centroid.
      Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
      Eigen::Vector3d atb = Eigen::Vector3d::Zero();
      for (int y = ya; y <= yb; ++y)
        for (int x = xa; x <= xb; ++x) {
          const double d = std::hypot(x - cx, y - cy);
          if (d <= rw || d > rw + 2.5) continue;
          const Eigen::Vector3d row(1.0, x - cx, y - cy);
          ata += row * row.transpose();
          atb += row * double(gray.at<float>(y, x));
        }
      const Eigen::Vector3d plane = ata.ldlt().solve(atb);
      double sw = 0, swx = 0, swy = 0, peak = 0;
      for (int y = ya; y <= yb; ++y)
        for (int x = xa; x <= xb; ++x) {
          if (std::hypot(x - cx, y - cy) > rw) continue;
          const double bg = plane(0) + plane(1) * (x - cx) + plane(2) * (y - cy);
          const double c = double(gray.at<float>(y, x)) - bg;
          peak = std::max(peak, c);
          // Silhouette weight: full inside the marker (above 35 % of its peak contrast, so
          // shading across the sphere does not pull the centre), partial on the anti-aliased rim.
          const double w = prev_peak > 0 ? std::clamp(c / (0.35 * prev_peak), 0.0, 1.0) : std::max(0.0, c);
          sw += w, swx += w * x, swy += w * y;
        }
      prev_peak = peak;
      if (sw <= 0) {
        ok = false;
        break;
      }
      cx = swx / sw, cy = swy / sw, contrast = peak;
    }
    if (!ok || contrast < p.min_contrast_gray) continue;
    PhotoMarker m;
    m.centre_px = {cx + 0.5, cy + 0.5};  // pixel index -> camera.h convention (centres at +0.5)
    m.radius_px = r_moment;
    m.contrast_gray = contrast;
    const double fill_score = std::min(fill, 1.0 / fill);
    m.score = std::clamp(roundness * fill_score * contrast / (contrast + p.min_contrast_gray), 0.0, 1.0);
    out.push_back(m);
  }
  std::stable_sort(out.begin(), out.end(), [](const PhotoMarker& a, const PhotoMarker& b) { return a.score > b.score; });
  return out;
}

std::vector<CtMarker> detect_ct_markers(const og::Volume& ct, const CtMarkerParams& p) {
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
  const double grid_var = ct.spacing_mm.squaredNorm() / 36.0;  // mean over axes of spacing^2 / 12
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
    const Eigen::Matrix3d cov = second / cnt - mean * mean.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d lam = (es.eigenvalues().array() - grid_var).max(1e-12).matrix();
    double roundness = std::sqrt(lam.minCoeff() / lam.maxCoeff());
    // A uniform ball of radius R has variance R^2/5 along every axis.
    const double r_moment = std::sqrt(5.0 * std::cbrt(lam.prod()));
    double fill = vol / (4.0 / 3.0 * kPi * r_moment * r_moment * r_moment);
    // A marker a few voxels across (3 mm in 1.5 mm slices) has no measurable shape: its voxels are
    // the partial-volume pattern of the grid, not of the sphere. Below kShapeVoxels the size and
    // the skin decide alone (and the score says the shape was not measured).
    constexpr size_t kShapeVoxels = 27;
    if (comp.size() >= kShapeVoxels) {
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
    m.centre_ct_mm = centre;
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

}  // namespace og::nhp
