// parse_source_spec and open_source (navigation/tracker_source.h).
#include <charconv>
#include <memory>

#include "engine/error.h"
#include "navigation/igtl_client.h"
#include "navigation/ndi_device.h"
#include "navigation/replay_source.h"
#include "navigation/tracker_source.h"
#include "navigation/ndi_capi.h"

#include <filesystem>
#include <system_error>

namespace og::nav {

namespace {

constexpr const char* kAccepted =
    "accepted: ndi-serial:DEVICE, ndi-tcp:HOST[:PORT] (default 8765), igtl:HOST[:PORT] (default 18944), replay:FILE";

[[noreturn]] void bad_spec(const std::string& text, const std::string& problem) {
  throw og::ArgumentError(std::string("source '").append(text).append("': ").append(problem).append(" (")
                              .append(kAccepted).append(")"));
}

// "HOST", "HOST:PORT", "[V6]" or "[V6]:PORT" -> host, port.
void parse_host_port(const std::string& text, const std::string& rest, std::uint16_t default_port,
                     SourceSpec& spec) {
  std::string host, port_text;
  bool has_port = false;
  if (!rest.empty() && rest.front() == '[') {
    const auto close = rest.find(']');
    if (close == std::string::npos) bad_spec(text, "unterminated '[' in the host");
    host = rest.substr(1, close - 1);
    const std::string after = rest.substr(close + 1);
    if (!after.empty()) {
      if (after.front() != ':') bad_spec(text, "expected ':PORT' after ']'");
      port_text = after.substr(1);
      has_port = true;
    }
  } else {
    const auto colon = rest.find(':');
    if (colon != std::string::npos && rest.find(':', colon + 1) != std::string::npos)
      bad_spec(text, "an IPv6 host needs brackets, [::1]:PORT");
    host = rest.substr(0, colon);
    if (colon != std::string::npos) {
      port_text = rest.substr(colon + 1);
      has_port = true;
    }
  }
  if (host.empty()) bad_spec(text, "empty host");
  spec.host = host;
  spec.port = default_port;
  if (has_port) {
    unsigned value = 0;
    const char* b = port_text.data();
    const char* e = b + port_text.size();
    const auto [ptr, ec] = std::from_chars(b, e, value);
    if (port_text.empty() || ec != std::errc() || ptr != e || value < 1 || value > 65535)
      bad_spec(text, std::string("port '").append(port_text).append("' is not a number in 1..65535"));
    spec.port = static_cast<std::uint16_t>(value);
  }
}

}  // namespace

SourceSpec parse_source_spec(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) bad_spec(text, "no scheme");
  const std::string scheme = text.substr(0, colon);
  const std::string rest = text.substr(colon + 1);
  SourceSpec spec;
  if (scheme == "ndi-serial") {
    spec.kind = SourceSpec::Kind::NdiSerial;
    if (rest.empty()) bad_spec(text, "empty device path");
    spec.path = rest;
  } else if (scheme == "replay") {
    spec.kind = SourceSpec::Kind::Replay;
    if (rest.empty()) bad_spec(text, "empty recording path");
    spec.path = rest;
  } else if (scheme == "ndi-tcp") {
    spec.kind = SourceSpec::Kind::NdiTcp;
    parse_host_port(text, rest, 8765, spec);
  } else if (scheme == "igtl") {
    spec.kind = SourceSpec::Kind::Igtl;
    parse_host_port(text, rest, 18944, spec);
  } else {
    bad_spec(text, std::string("unknown scheme '").append(scheme).append("'"));
  }
  return spec;
}

std::unique_ptr<TrackerSource> open_source(const SourceSpec& spec, const SourceOptions& options) {
  const bool ndi = spec.kind == SourceSpec::Kind::NdiSerial || spec.kind == SourceSpec::Kind::NdiTcp;
  if (!ndi && !options.rom_files.empty())
    throw og::ArgumentError(std::string("--tool ").append(options.rom_files.front().first).append("=")
                                .append(options.rom_files.front().second)
                                .append(": .rom tool definitions only apply to NDI sources"));
  for (const auto& [tool, rom] : options.rom_files) {  // a bad .rom is named now, not later on the I/O thread
    std::error_code ec;
    const auto size = std::filesystem::file_size(rom, ec);
    if (ec) throw og::IoError(rom, std::string("tool '").append(tool).append("': cannot read the .rom file: ").append(ec.message()));
    if (size == 0 || size > ndi::kMaxRomBytes)
      throw og::IoError(rom, std::string("tool '").append(tool).append("': a .rom tool definition has 1 to ")
                                 .append(std::to_string(ndi::kMaxRomBytes)).append(" bytes, this file has ")
                                 .append(std::to_string(size)));
  }
  if (options.igtl_request_tracking_data_ms < 0)
    throw og::ArgumentError("open_source: the OpenIGTLink tracking-data resolution must be >= 0 ms");
  switch (spec.kind) {
    case SourceSpec::Kind::NdiSerial: {
      NdiClientConfig config;
      config.tool_names = options.tool_names;
      config.rom_files = options.rom_files;
      config.comm_baud = options.comm_baud;
      const std::string path = spec.path;
      return std::make_unique<NdiClient>([path] { return std::make_unique<SerialPort>(path, 9600); }, config,
                                         "ndi-serial:" + path);
    }
    case SourceSpec::Kind::NdiTcp: {
      NdiClientConfig config;
      config.tool_names = options.tool_names;
      config.rom_files = options.rom_files;
      const std::string host = spec.host;
      const std::uint16_t port = spec.port;
      return std::make_unique<NdiClient>([host, port] { return std::make_unique<TcpStream>(host, port); }, config,
                                         std::string("ndi-tcp:").append(host).append(":").append(std::to_string(port)));
    }
    case SourceSpec::Kind::Igtl: {
      IgtlClientConfig config;
      config.host = spec.host;
      config.port = spec.port;
      config.accept_names = options.tool_names;
      config.request_tracking_data_ms = options.igtl_request_tracking_data_ms;
      return std::make_unique<IgtlClient>(config);
    }
    case SourceSpec::Kind::Replay: {
      ReplayOptions ro;
      ro.pace = options.replay_max_speed ? ReplayPace::AsFastAsPossible : ReplayPace::Recorded;
      ro.tool_names = options.tool_names;
      return std::make_unique<ReplaySource>(spec.path, ro);
    }
  }
  throw og::ArgumentError("open_source: unknown source kind");
}

}  // namespace og::nav
