// Decoding and rescaling DICOM pixels (dicom_internal.h).
#include "dicom_internal.h"

namespace og::dicom {

Pixels load_pixels(const std::string& file, bool keep_dataset) {
  gdcm::ImageReader reader;
  reader.SetFileName(file.c_str());
  if (!reader.Read()) throw IoError(file, "GDCM cannot read this DICOM image (truncated or corrupt file?)");
  const gdcm::Image& image = reader.GetImage();
  Pixels p;
  p.format = image.GetPixelFormat();
  p.photometric = trim(image.GetPhotometricInterpretation().GetString() ? image.GetPhotometricInterpretation().GetString() : "");
  const unsigned* d = image.GetDimensions();
  p.dims[0] = d[0];
  p.dims[1] = d[1];
  p.dims[2] = image.GetNumberOfDimensions() >= 3 ? d[2] : 1;
  if (p.format.GetSamplesPerPixel() != 1)
    throw IoError(file, "colour (RGB) image with " + std::to_string(p.format.GetSamplesPerPixel()) +
                            " samples per pixel; only grey-scale (scalar) images can be read");
  if (p.photometric.rfind("MONOCHROME", 0) != 0)
    throw IoError(file, "photometric interpretation " + (p.photometric.empty() ? std::string("unknown") : p.photometric) +
                            " is not grey-scale (only MONOCHROME1/2 scalar images can be read, not RGB or palette)");
  const unsigned bits_allocated = p.format.GetBitsAllocated();
  if (bits_allocated != 8 && bits_allocated != 16 && bits_allocated != 32 && bits_allocated != 64)
    throw IoError(file, "unsupported pixel format: " + std::to_string(bits_allocated) +
                            " bits allocated per pixel (a binary segmentation or packed image?); only 8, 16, 32 "
                            "or 64-bit grey-scale pixels can be read");
  const unsigned long length = image.GetBufferLength();
  const size_t bytes_per_sample = (p.format.GetBitsAllocated() + 7u) / 8u;
  const size_t expected = size_t(p.dims[0]) * p.dims[1] * p.dims[2] * bytes_per_sample;
  const std::string ts = reader.GetFile().GetHeader().GetDataSetTransferSyntax().GetString()
                             ? reader.GetFile().GetHeader().GetDataSetTransferSyntax().GetString()
                             : "?";
  if (length < expected)
    throw IoError(file, "pixel data is truncated or has the wrong size (" + std::to_string(length) + " bytes, " +
                            std::to_string(expected) + " needed)");
  p.buffer.resize(length);
  if (!image.GetBuffer(p.buffer.data()))
    throw IoError(file, "cannot decode the pixel data (transfer syntax " + ts +
                            "): truncated, corrupt, or a compression GDCM does not support");
  for (int a = 0; a < 3; ++a) {
    p.origin[a] = image.GetOrigin(unsigned(a));
    p.spacing[a] = image.GetSpacing(unsigned(a));
  }
  for (int a = 0; a < 6; ++a) p.cosines[a] = image.GetDirectionCosines(unsigned(a));
  p.slope = image.GetSlope();
  p.intercept = image.GetIntercept();
  if (keep_dataset) p.dataset = reader.GetFile().GetDataSet();
  return p;
}

template <class T>
T load_as(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

/// Converts one frame of `px` into `out` (n values) as round(stored * slope + intercept).
void convert_frame(const Pixels& px, size_t frame, double slope, double intercept, int16_t* out,
                   const std::string& file) {
  const size_t n = size_t(px.dims[0]) * px.dims[1];
  const gdcm::PixelFormat::ScalarType st = px.format.GetScalarType();
  const unsigned bits_stored = px.format.GetBitsStored();
  const bool is_signed = px.format.GetPixelRepresentation() == 1;

  auto out_of_range = [&](double hu, double stored) {
    std::ostringstream s;
    s.precision(10);
    s << "voxel value " << hu << " (stored " << stored << " x rescale slope " << slope << " + intercept " << intercept
      << ") is out of the int16 range og volumes hold";
    throw IoError(file, s.str());
  };

  auto run = [&](auto tag) {
    using T = decltype(tag);
    const size_t bytes = sizeof(T);
    const char* src = px.buffer.data() + frame * n * bytes;
    // Integer samples with fewer stored than allocated bits: mask the unused bits (overlays) and
    // sign-extend signed values.
    int64_t mask = -1;
    bool extend = false;
    if constexpr (std::is_integral_v<T>) {
      if (bits_stored > 0 && bits_stored < 8 * sizeof(T)) {
        mask = (int64_t(1) << bits_stored) - 1;
        extend = is_signed;
      }
    }
    auto stored_value = [&](size_t idx) -> double {
      const T raw = load_as<T>(src + idx * bytes);
      if constexpr (std::is_integral_v<T>) {
        int64_t v = int64_t(raw);
        if (mask != -1) {
          v &= mask;
          if (extend && (v >> (bits_stored - 1)) & 1) v -= int64_t(1) << bits_stored;
        }
        return double(v);
      } else {
        return double(raw);
      }
    };
    const bool integral_shift = std::is_integral_v<T> && slope == 1.0 && intercept == std::floor(intercept) &&
                                std::abs(intercept) < 1e9;
    if (integral_shift) {
      const int64_t shift = int64_t(intercept);
      for (size_t idx = 0; idx < n; ++idx) {
        const int64_t v = int64_t(stored_value(idx)) + shift;
        if (v < INT16_MIN || v > INT16_MAX) out_of_range(double(v), double(v - shift));
        out[idx] = int16_t(v);
      }
    } else {
      for (size_t idx = 0; idx < n; ++idx) {
        const double s = stored_value(idx);
        const double v = std::nearbyint(s * slope + intercept);
        if (!(v >= INT16_MIN && v <= INT16_MAX)) out_of_range(s * slope + intercept, s);
        out[idx] = int16_t(v);
      }
    }
  };

  switch (st) {
    case gdcm::PixelFormat::UINT8: run(uint8_t{}); break;
    case gdcm::PixelFormat::INT8: run(int8_t{}); break;
    case gdcm::PixelFormat::UINT16: run(uint16_t{}); break;
    case gdcm::PixelFormat::INT16: run(int16_t{}); break;
    case gdcm::PixelFormat::UINT32: run(uint32_t{}); break;
    case gdcm::PixelFormat::INT32: run(int32_t{}); break;
    case gdcm::PixelFormat::FLOAT32: run(float{}); break;
    case gdcm::PixelFormat::FLOAT64: run(double{}); break;
    default:
      throw IoError(file, std::string("unsupported pixel format ") + px.format.GetScalarTypeAsString() + " (" +
                              std::to_string(px.format.GetBitsAllocated()) + " bits allocated)");
  }
}

}  // namespace og::dicom
