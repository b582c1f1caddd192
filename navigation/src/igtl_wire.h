#pragma once
// Private to og_navigation: the OpenIGTLink wire format shared by igtl_client.cpp and
// igtl_server.cpp (header v1/v2, big-endian fields, the version-2 extended header).
#include <igtl_util.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

namespace og::nav::igtl_wire {

/// Bytes of the OpenIGTLink header.
inline constexpr std::size_t kHeaderBytes = 58;
/// Bytes of the version-2 extended header (EXT_HEADER_SIZE, METADATA_HEADER_SIZE, METADATA_SIZE, MESSAGE_ID).
inline constexpr std::uint16_t kExtHeaderBytes = 12;

/// Big-endian unsigned integer of `n` bytes at p.
inline std::uint64_t get_be(const std::uint8_t* p, int n) {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}
/// Appends v as `n` big-endian bytes.
inline void put_be(std::vector<std::uint8_t>& b, std::uint64_t v, int n) {
  for (int i = n - 1; i >= 0; --i) b.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
/// Big-endian IEEE float32 at p.
inline float get_f32(const std::uint8_t* p) {
  const auto u = static_cast<std::uint32_t>(get_be(p, 4));
  float f = 0;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

/// A decoded header.
struct Header {
  std::uint16_t version = 0;
  std::string type, device;
  double time_s = 0.0;  ///< seconds + fraction / 2^32
  std::uint64_t timestamp = 0, body_size = 0, crc = 0;
};

/// Decodes a 58-byte header.
inline Header parse_header(const std::uint8_t* p) {
  Header h;
  h.version = static_cast<std::uint16_t>(get_be(p, 2));
  h.type.assign(reinterpret_cast<const char*>(p + 2), strnlen(reinterpret_cast<const char*>(p + 2), 12));
  h.device.assign(reinterpret_cast<const char*>(p + 14), strnlen(reinterpret_cast<const char*>(p + 14), 20));
  h.timestamp = get_be(p + 34, 8);
  h.body_size = get_be(p + 42, 8);
  h.crc = get_be(p + 50, 8);
  h.time_s = static_cast<double>(h.timestamp >> 32) + static_cast<double>(h.timestamp & 0xFFFFFFFFu) / 4294967296.0;
  return h;
}

/// The 64-bit timestamp (seconds << 32 | fraction) of `time_s` >= 0.
inline std::uint64_t timestamp_of(double time_s) {
  const double sec = std::floor(time_s);
  auto frac = static_cast<std::uint64_t>(std::llround((time_s - sec) * 4294967296.0));
  auto s = static_cast<std::uint64_t>(sec);
  if (frac > 0xFFFFFFFFu) {
    frac = 0;
    ++s;
  }
  return (s << 32) | frac;
}

/// A whole message: header (version, type, device, timestamp, size, CRC-64 of body) + body.
inline std::vector<std::uint8_t> message(std::uint16_t version, const std::string& type, const std::string& device,
                                         std::uint64_t timestamp, const std::vector<std::uint8_t>& body) {
  std::vector<std::uint8_t> m;
  m.reserve(kHeaderBytes + body.size());
  put_be(m, version, 2);
  for (std::size_t i = 0; i < 12; ++i) m.push_back(i < type.size() ? static_cast<std::uint8_t>(type[i]) : 0);
  for (std::size_t i = 0; i < 20; ++i) m.push_back(i < device.size() ? static_cast<std::uint8_t>(device[i]) : 0);
  put_be(m, timestamp, 8);
  put_be(m, body.size(), 8);
  std::vector<std::uint8_t> copy(body);  // crc64 takes a non-const pointer
  put_be(m, body.empty() ? 0 : crc64(copy.data(), copy.size(), 0), 8);
  m.insert(m.end(), body.begin(), body.end());
  return m;
}

/// STT_QTDATA / STT_TDATA: resolution (int32 ms) + coordinate name (char[32], empty).
inline std::vector<std::uint8_t> start_message(const std::string& type, int resolution_ms) {
  std::vector<std::uint8_t> body;
  put_be(body, static_cast<std::uint32_t>(resolution_ms), 4);
  body.resize(36, 0);
  return message(1, type, "", 0, body);
}
/// A message with an empty body (STP_*).
inline std::vector<std::uint8_t> header_only(const std::string& type) { return message(1, type, "", 0, {}); }

/// A version-2 body: extended header (12, METADATA_HEADER_SIZE = 2, METADATA_SIZE = 0, message id),
/// the content, then the metadata header with index count 0 (an empty metadata section).
inline std::vector<std::uint8_t> v2_body(const std::uint8_t* content, std::size_t size, std::uint32_t message_id) {
  std::vector<std::uint8_t> b;
  b.reserve(kExtHeaderBytes + size + 2);
  put_be(b, kExtHeaderBytes, 2);
  put_be(b, 2, 2);
  put_be(b, 0, 4);
  put_be(b, message_id, 4);
  b.insert(b.end(), content, content + size);
  put_be(b, 0, 2);
  return b;
}

/// Where the content of a version-2 body lies.
struct Extended {
  std::uint64_t header_size = 0;   ///< EXT_HEADER_SIZE (content offset)
  std::uint64_t content_size = 0;  ///< body - extended header - metadata header - metadata
};
/// Decodes the extended header of a version-2 body; nullopt when it is inconsistent.
inline std::optional<Extended> parse_extended(const std::uint8_t* body, std::uint64_t body_size) {
  if (body_size < kExtHeaderBytes) return std::nullopt;
  const std::uint64_t ext = get_be(body, 2), meta_header = get_be(body + 2, 2), meta = get_be(body + 4, 4);
  if (ext < kExtHeaderBytes || ext + meta_header + meta > body_size) return std::nullopt;
  return Extended{ext, body_size - ext - meta_header - meta};
}

}  // namespace og::nav::igtl_wire
