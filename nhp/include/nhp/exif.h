#pragma once
// The lens data a photo's EXIF block carries (for equation (11)), read with libexif.
#include <optional>
#include <string>

namespace og::nhp {

/// What the EXIF block says about the lens and the sensor.
struct ExifLens {
  double focal_mm = 0;                          ///< FocalLength (tag 0x920A)
  std::optional<int> image_width_px;            ///< PixelXDimension (0xA002), when present
  std::optional<double> focal_plane_px_per_mm;  ///< FocalPlaneXResolution / ResolutionUnit
  /// image_width_px / focal_plane_px_per_mm, when both are present.
  std::optional<double> sensor_width_mm;
};

/// Reads the lens data of a JPEG (or any file libexif understands). Returns nullopt when the file
/// has no EXIF block or no positive FocalLength; throws og::IoError when it cannot be opened.
/// ResolutionUnit: 2 = inch, 3 = cm (EXIF), 4 = mm, 5 = um (non-standard, seen in the wild);
/// any other unit leaves focal_plane_px_per_mm empty.
std::optional<ExifLens> read_exif_lens(const std::string& path);

}  // namespace og::nhp
