// The photo camera (eq. 11) and the EXIF lens reader.
#include "nhp/camera.h"
#include "nhp/exif.h"

#include "engine/error.h"

#include <libexif/exif-data.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>

namespace og::nhp {
namespace {

std::string number(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

void require_positive(double value, const char* name) {
  if (!std::isfinite(value) || value <= 0)
    throw ArgumentError(std::string(name).append(" must be finite and positive (got ").append(number(value)).append(")"));
}

}  // namespace

double focal_length_px(double image_width_px, double focal_mm, double sensor_width_mm) {
  require_positive(image_width_px, "image_width_px");
  require_positive(focal_mm, "focal_mm");
  require_positive(sensor_width_mm, "sensor_width_mm");
  return image_width_px * focal_mm / sensor_width_mm;
}

CameraModel CameraModel::from_lens(int width_px, int height_px, double focal_mm, double sensor_width_mm) {
  if (width_px <= 0) throw ArgumentError(std::string("width_px must be positive (got ").append(std::to_string(width_px)).append(")"));
  if (height_px <= 0) throw ArgumentError(std::string("height_px must be positive (got ").append(std::to_string(height_px)).append(")"));
  CameraModel camera;
  camera.width_px = width_px;
  camera.height_px = height_px;
  camera.f_px = focal_length_px(width_px, focal_mm, sensor_width_mm);
  camera.cx_px = 0.5 * width_px;
  camera.cy_px = 0.5 * height_px;
  return camera;
}

Eigen::Vector2d CameraModel::project(const Eigen::Vector3d& p_cam_mm) const {
  if (!(p_cam_mm.z() > 0)) throw ArgumentError(std::string("project: point z must be positive (got ").append(number(p_cam_mm.z())).append(" mm)"));
  return {cx_px + f_px * p_cam_mm.x() / p_cam_mm.z(), cy_px + f_px * p_cam_mm.y() / p_cam_mm.z()};
}

void CameraModel::validate() const {
  if (width_px <= 0) throw ArgumentError(std::string("CameraModel.width_px must be positive (got ").append(std::to_string(width_px)).append(")"));
  if (height_px <= 0) throw ArgumentError(std::string("CameraModel.height_px must be positive (got ").append(std::to_string(height_px)).append(")"));
  require_positive(f_px, "CameraModel.f_px");
  if (!std::isfinite(cx_px) || cx_px < 0 || cx_px > width_px)
    throw ArgumentError(std::string("CameraModel.cx_px must lie in [0, width_px] (got ").append(number(cx_px)).append(")"));
  if (!std::isfinite(cy_px) || cy_px < 0 || cy_px > height_px)
    throw ArgumentError(std::string("CameraModel.cy_px must lie in [0, height_px] (got ").append(number(cy_px)).append(")"));
  for (std::size_t i = 0; i < distortion.size(); ++i)
    if (!std::isfinite(distortion[i]))
      throw ArgumentError(std::string("CameraModel.distortion[").append(std::to_string(i)).append("] must be finite"));
}

std::optional<ExifLens> read_exif_lens(const std::string& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw IoError(path, "cannot open the file");
  }
  std::unique_ptr<ExifData, void (*)(ExifData*)> data(exif_data_new_from_file(path.c_str()), exif_data_unref);
  if (!data) return std::nullopt;
  const ExifByteOrder order = exif_data_get_byte_order(data.get());
  const auto find = [&](ExifTag tag) -> ExifEntry* {
    for (ExifContent* ifd : data->ifd)
      if (ifd)
        if (ExifEntry* entry = exif_content_get_entry(ifd, tag)) return entry;
    return nullptr;
  };
  const auto rational = [&](ExifTag tag) -> std::optional<double> {
    ExifEntry* entry = find(tag);
    if (!entry || entry->format != EXIF_FORMAT_RATIONAL || entry->components < 1 || entry->size < 8) return std::nullopt;
    const ExifRational r = exif_get_rational(entry->data, order);
    if (r.denominator == 0) return std::nullopt;
    return double(r.numerator) / double(r.denominator);
  };
  const auto integer = [&](ExifTag tag) -> std::optional<long> {
    ExifEntry* entry = find(tag);
    if (!entry || entry->components < 1) return std::nullopt;
    if (entry->format == EXIF_FORMAT_SHORT && entry->size >= 2) return long(exif_get_short(entry->data, order));
    if (entry->format == EXIF_FORMAT_LONG && entry->size >= 4) return long(exif_get_long(entry->data, order));
    return std::nullopt;
  };

  const std::optional<double> focal = rational(EXIF_TAG_FOCAL_LENGTH);
  if (!focal || !(*focal > 0)) return std::nullopt;
  ExifLens lens;
  lens.focal_mm = *focal;
  if (const auto width = integer(EXIF_TAG_PIXEL_X_DIMENSION); width && *width > 0) lens.image_width_px = int(*width);
  const std::optional<double> resolution = rational(EXIF_TAG_FOCAL_PLANE_X_RESOLUTION);
  const std::optional<long> unit = integer(EXIF_TAG_FOCAL_PLANE_RESOLUTION_UNIT);
  if (resolution && *resolution > 0 && unit) {
    double unit_mm = 0;
    switch (*unit) {
      case 2: unit_mm = 25.4; break;
      case 3: unit_mm = 10.0; break;
      case 4: unit_mm = 1.0; break;
      case 5: unit_mm = 1e-3; break;
      default: break;
    }
    if (unit_mm > 0) lens.focal_plane_px_per_mm = *resolution / unit_mm;
  }
  if (lens.image_width_px && lens.focal_plane_px_per_mm)
    lens.sensor_width_mm = double(*lens.image_width_px) / *lens.focal_plane_px_per_mm;
  return lens;
}

}  // namespace og::nhp
