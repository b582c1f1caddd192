// The OpenIGTLink client: a plain non-blocking TCP socket, every wait through poll() in short
// slices (so stop() is prompt), the 58-byte header and the body decoded by hand (big-endian), the
// body CRC-64 checked with libOpenIGTLink's crc64 (ECMA-182).
#include "navigation/igtl_client.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <igtl_util.h>

#include <Eigen/Geometry>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>

#include "igtl_wire.h"
#include "navigation/igtl_decode.h"

namespace og::nav {
namespace {

constexpr int kSliceMs = 50;

std::string errno_text(const std::string& what) { return std::string(what).append(": ").append(std::strerror(errno)); }

}  // namespace

struct IgtlClient::Impl {
  std::thread thread;
  std::atomic<bool> stop{false};
  mutable std::mutex mutex;  // guards stats, igtl, error
  SourceStats stats;
  IgtlClientStats igtl;
  std::string error;
  /// Device frames: one per distinct header timestamp (the tools of one tracker frame carry one
  /// timestamp, in one TDATA / QTDATA message or in TRANSFORMs stamped alike), counted from 1.
  std::uint64_t frame = 0;
  std::uint64_t last_stamp = 0;
  int fd = -1;

  void set_error(const std::string& e) {
    std::lock_guard lock(mutex);
    error = e;
  }
  template <typename F>
  void count(F f) {
    std::lock_guard lock(mutex);
    f();
  }
  void close_fd() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  /// Sleeps `ms` in slices; false when stop was requested.
  bool sleep_ms(int ms) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (!stop.load()) {
      const auto now = std::chrono::steady_clock::now();
      if (now >= until) return true;
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - now).count();
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min<long long>(left, kSliceMs)));
    }
    return false;
  }
};

namespace {

enum class ReadResult { Ok, Closed, Stopped };

/// Reads exactly n bytes (into `out`, or discarded when out is null).
ReadResult read_exact(int fd, std::uint8_t* out, std::uint64_t n, const std::atomic<bool>& stop) {
  std::array<std::uint8_t, 4096> sink{};
  std::uint64_t got = 0;
  while (got < n) {
    if (stop.load()) return ReadResult::Stopped;
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, kSliceMs);
    if (r < 0) {
      if (errno == EINTR) continue;
      return ReadResult::Closed;
    }
    if (r == 0) continue;
    const std::uint64_t want = n - got;
    std::uint8_t* dst = out ? out + got : sink.data();
    const std::size_t chunk = out ? static_cast<std::size_t>(want) : static_cast<std::size_t>(std::min<std::uint64_t>(want, sink.size()));
    const ssize_t k = ::recv(fd, dst, chunk, 0);
    if (k == 0) return ReadResult::Closed;
    if (k < 0) {
      if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
      return ReadResult::Closed;
    }
    got += static_cast<std::uint64_t>(k);
  }
  return ReadResult::Ok;
}

bool send_all(int fd, const std::vector<std::uint8_t>& bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, 500) <= 0) return false;
    const ssize_t k = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (k <= 0) {
      if (k < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      return false;
    }
    sent += static_cast<std::size_t>(k);
  }
  return true;
}

/// Non-blocking connect with a timeout, polled in slices. Returns the fd or -1 (error set).
int connect_to(const IgtlClientConfig& c, const std::atomic<bool>& stop, std::string& error) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string port = std::to_string(c.port);
  if (::getaddrinfo(c.host.c_str(), port.c_str(), &hints, &res) != 0 || res == nullptr) {
    error = std::string(c.host).append(": cannot resolve host");
    return -1;
  }
  const int fd = ::socket(res->ai_family, res->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, res->ai_protocol);
  if (fd < 0) {
    ::freeaddrinfo(res);
    error = errno_text("socket");
    return -1;
  }
  const std::string where = std::string(c.host).append(":").append(port);
  int r = ::connect(fd, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  if (r < 0 && errno != EINPROGRESS) {
    error = errno_text(where);
    ::close(fd);
    return -1;
  }
  if (r < 0) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(c.connect_timeout_ms);
    for (;;) {
      if (stop.load()) {
        ::close(fd);
        error = where + ": stopped while connecting";
        return -1;
      }
      if (std::chrono::steady_clock::now() >= until) {
        ::close(fd);
        error = std::string(where).append(": no connection within ").append(std::to_string(c.connect_timeout_ms)).append(" ms");
        return -1;
      }
      pollfd p{fd, POLLOUT, 0};
      r = ::poll(&p, 1, kSliceMs);
      if (r > 0) break;
    }
    int so_error = 0;
    socklen_t len = sizeof so_error;
    ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so_error, &len);
    if (so_error != 0) {
      errno = so_error;
      error = errno_text(where);
      ::close(fd);
      return -1;
    }
  }
  int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return fd;
}

}  // namespace

IgtlClient::IgtlClient(IgtlClientConfig config) : impl_(std::make_unique<Impl>()), config_(std::move(config)) {}

IgtlClient::~IgtlClient() { stop(); }

void IgtlClient::start() {
  if (impl_->thread.joinable()) return;
  impl_->stop.store(false);
  state_.store(SourceState::Connecting);
  impl_->thread = std::thread([this] {
    Impl& im = *impl_;
    const bool ask = config_.request_tracking_data_ms > 0;
    auto accepted = [this](const std::string& name) {
      if (config_.accept_names.empty()) return true;
      for (const auto& a : config_.accept_names)
        if (a == name) return true;
      return false;
    };
    while (!im.stop.load()) {
      if (state_.load() != SourceState::LostContact) state_.store(SourceState::Connecting);
      std::string err;
      im.fd = connect_to(config_, im.stop, err);
      if (im.fd < 0) {
        if (im.stop.load()) break;
        im.set_error(err);
        state_.store(SourceState::LostContact);
        im.sleep_ms(config_.retry_delay_ms);
        continue;
      }
      im.count([&] { ++im.stats.sessions; });
      state_.store(SourceState::Tracking);
      if (ask) {
        for (const char* type : {"STT_QTDATA", "STT_TDATA"})
          send_all(im.fd, igtl_wire::start_message(type, config_.request_tracking_data_ms));
      }
      bool framing_lost = false;
      ReadResult rr = ReadResult::Ok;
      std::vector<std::uint8_t> body;
      while (!im.stop.load()) {
        std::array<std::uint8_t, igtl_wire::kHeaderBytes> hb{};
        rr = read_exact(im.fd, hb.data(), hb.size(), im.stop);
        if (rr != ReadResult::Ok) break;
        const igtl_wire::Header h = igtl_wire::parse_header(hb.data());
        const std::int64_t host_ns = host_now_ns();
        if (h.version != 1 && h.version != 2) {
          im.count([&] { ++im.stats.other_errors; });
          im.set_error(std::string("igtl: header version ").append(std::to_string(h.version)).append(" (garbage on the stream); reconnecting"));
          framing_lost = true;
          break;
        }
        if (h.body_size > config_.max_body_bytes) {
          im.count([&] { ++im.stats.other_errors; });
          im.set_error(std::string("igtl: ").append(h.type).append(" body of ").append(std::to_string(h.body_size)).append(" bytes exceeds the limit; skipped"));
          rr = read_exact(im.fd, nullptr, h.body_size, im.stop);
          if (rr != ReadResult::Ok) break;
          continue;
        }
        body.resize(static_cast<std::size_t>(h.body_size));
        rr = read_exact(im.fd, body.data(), h.body_size, im.stop);
        if (rr != ReadResult::Ok) break;
        const IgtlDecoded msg = decode_igtl_message(hb, body);
        const std::string& type = msg.type;
        if (msg.outcome == IgtlOutcome::Ignored) {
          im.count([&] {
            if (msg.version2) ++im.igtl.version2;
            ++im.igtl.ignored;
          });
          continue;
        }
        if (msg.outcome != IgtlOutcome::Poses) {
          im.count([&] {
            if (msg.outcome == IgtlOutcome::BadCrc) ++im.stats.crc_errors;
            else ++im.stats.other_errors;
            if (msg.version2) ++im.igtl.version2;
          });
          im.set_error(msg.error);
          continue;
        }
        if (msg.version2) im.count([&] { ++im.igtl.version2; });
        auto poses = msg.poses;
        // Device frames: a QTDATA / TDATA message carries every tool of one tracker frame (a new
        // frame unless stamped like the previous message); TRANSFORM / POSITION carry one tool,
        // so only equal timestamps tie them to one instant, and an unstamped one (timestamp 0, as
        // the reference example servers send) is of no known instant: frame 0.
        const std::uint64_t stamp = h.timestamp;
        const bool whole_frame = type == "QTDATA" || type == "TDATA";
        if (stamp != 0 ? stamp != im.last_stamp : whole_frame) ++im.frame;
        im.last_stamp = stamp;
        const std::uint64_t device_frame = stamp == 0 && !whole_frame ? 0 : im.frame;
        std::uint64_t ignored = 0;
        std::uint64_t pushed = 0, dropped = 0;
        for (auto& [name, T] : poses) {
          if (!accepted(name)) {
            ++ignored;
            continue;
          }
          TrackerSample s;
          s.set_tool_name(name);
          s.set_T_tracker_tool(T);
          s.device_frame = device_frame;
          s.device_time_s = h.time_s;
          s.host_time_ns = host_ns;
          s.status = ToolStatus::Ok;
          s.marker_rms_mm = 0.0;
          if (ring_.try_push(s)) ++pushed;
          else ++dropped;
        }
        im.count([&] {
          ++im.stats.frames;
          im.stats.samples += pushed;
          im.stats.dropped += dropped;
          im.igtl.ignored += ignored;
          if (type == "TRANSFORM") ++im.igtl.transform;
          else if (type == "POSITION") ++im.igtl.position;
          else if (type == "QTDATA") ++im.igtl.qtdata;
          else ++im.igtl.tdata;
        });
      }
      if (im.stop.load() || rr == ReadResult::Stopped) {
        if (ask) {
          for (const char* type : {"STP_QTDATA", "STP_TDATA"}) send_all(im.fd, igtl_wire::header_only(type));
        }
        im.close_fd();
        break;
      }
      im.close_fd();
      if (!framing_lost) im.set_error(std::string(config_.host).append(":").append(std::to_string(config_.port)).append(": connection closed"));
      im.count([&] { ++im.stats.lost_contact; });
      state_.store(SourceState::LostContact);
      im.sleep_ms(config_.retry_delay_ms);
    }
    im.close_fd();
  });
}

void IgtlClient::stop() {
  impl_->stop.store(true);
  if (impl_->thread.joinable()) {
    impl_->thread.join();
    state_.store(SourceState::Stopped);
  }
}

SourceStats IgtlClient::source_stats() const {
  std::lock_guard lock(impl_->mutex);
  SourceStats s = impl_->stats;
  s.dropped = ring_.dropped();
  return s;
}

IgtlClientStats IgtlClient::igtl_stats() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->igtl;
}

std::string IgtlClient::last_error() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->error;
}

std::string IgtlClient::description() const {
  return std::string("igtl:").append(config_.host).append(":").append(std::to_string(config_.port));
}

}  // namespace og::nav
