// The simulated Polaris: one thread polls a pty master or a TCP listener + connection, parses
// Combined API commands and answers them with codec-compatible replies.
#include "navigation/ndi_simulator.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <string_view>

#include "engine/error.h"
#include "navigation/ndi_capi.h"
#include "navigation/tracker_sample.h"

namespace og::nav {
namespace {

std::string errno_text(const char* what) { return std::string(what).append(": ").append(std::strerror(errno)); }

std::string hex(unsigned v, int digits) {
  static constexpr char d[] = "0123456789ABCDEF";
  std::string s(static_cast<std::size_t>(digits), '0');
  for (int i = digits - 1; i >= 0; --i, v >>= 4) s[static_cast<std::size_t>(i)] = d[v & 0x0F];
  return s;
}

void put_u16(std::vector<std::uint8_t>& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v & 0xFF));
  b.push_back(static_cast<std::uint8_t>(v >> 8));
}
void put_u32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
void put_f32(std::vector<std::uint8_t>& b, double v) {
  const float f = static_cast<float>(v);
  std::uint32_t u = 0;
  std::memcpy(&u, &f, sizeof u);
  put_u32(b, u);
}

void close_fd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

}  // namespace

using ReplyObserverFn = std::function<void(std::uint32_t, std::int64_t)>;

struct NdiSimulator::Impl {
  NdiSimulatorConfig config;
  std::mt19937_64 rng;
  bool tcp = false;
  int listen_fd = -1;
  int conn_fd = -1;  // TCP connection or pty master
  int wake_fd = -1;
  std::atomic<bool> stop{false};
  std::atomic<int> request{0};  // 1 unplug, 2 replug
  std::atomic<int> done{0};     // incremented when a request was carried out
  std::string request_error;
  mutable std::mutex mutex;     // guards out_of_volume, missing, roms, observer
  std::set<std::uint8_t> out_of_volume, missing;
  std::map<std::uint8_t, std::vector<std::uint8_t>> roms;  // PVWR bytes per passive handle
  std::shared_ptr<const ReplyObserverFn> observer;
  std::size_t passive_allocated = 0;  // PHRQ requests served since RESET
  std::chrono::steady_clock::time_point tstart{};
  // device state (reset per RESET)
  bool initialised = false, tracking = false;
  std::set<std::uint8_t> inited, enabled;
  std::string line;

  void listen_on(std::uint16_t port) {
    listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (listen_fd < 0) throw og::IoError("NDI simulator", errno_text("socket"));
    const int one = 1;
    ::setsockopt(listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(port);
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(listen_fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 || ::listen(listen_fd, 1) != 0) {
      const std::string msg = errno_text("bind/listen");
      close_fd(listen_fd);
      throw og::IoError(std::string("127.0.0.1:").append(std::to_string(port)), msg);
    }
  }

  void send(const std::vector<std::uint8_t>& bytes) {
    std::size_t done_bytes = 0;
    for (int tries = 0; done_bytes < bytes.size() && conn_fd >= 0 && tries < 1000; ++tries) {
      const ssize_t n = tcp ? ::send(conn_fd, bytes.data() + done_bytes, bytes.size() - done_bytes, MSG_NOSIGNAL)
                            : ::write(conn_fd, bytes.data() + done_bytes, bytes.size() - done_bytes);
      if (n > 0) {
        done_bytes += static_cast<std::size_t>(n);
      } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
        pollfd p{conn_fd, POLLOUT, 0};
        ::poll(&p, 1, 5);
      } else {
        return;  // peer gone; the read side notices
      }
    }
  }

  std::vector<std::uint8_t> ascii(const std::string& text, bool corrupt) {
    std::uint16_t crc = ndi::crc16(text);
    if (corrupt) crc = static_cast<std::uint16_t>(crc ^ 0x5555);
    const std::string s = std::string(text).append(hex(crc, 4)).append("\r");
    return {s.begin(), s.end()};
  }

  // The wired tools, then the passive tools handed out by PHRQ so far.
  std::vector<const SimTool*> active() const {
    std::vector<const SimTool*> list;
    for (const SimTool& t : config.tools) list.push_back(&t);
    for (std::size_t i = 0; i < passive_allocated; ++i) list.push_back(&config.passive_tools[i]);
    return list;
  }

  std::string phsr(unsigned which) const {
    std::vector<const SimTool*> list;
    for (const SimTool* tp : active()) {
      const SimTool& t = *tp;
      const bool i = inited.count(t.handle) != 0, e = enabled.count(t.handle) != 0;
      if (which == 0 || (which == 2 && !i) || (which == 3 && i && !e) || (which == 4 && e)) list.push_back(&t);
    }
    std::string out = hex(static_cast<unsigned>(list.size()), 2);
    for (const SimTool* t : list) {
      unsigned status = ndi::port_status::occupied;
      if (inited.count(t->handle)) status |= ndi::port_status::initialized;
      if (enabled.count(t->handle)) status |= ndi::port_status::enabled;
      out.append(hex(t->handle, 2)).append(hex(status, 3));
    }
    return out;
  }

  std::vector<std::uint8_t> bx(std::uint32_t frame, bool corrupt) {
    std::vector<std::uint8_t> body;
    const std::vector<const SimTool*> tools = active();
    body.push_back(static_cast<std::uint8_t>(tools.size()));
    std::set<std::uint8_t> oov, miss;
    {
      std::lock_guard<std::mutex> lock(mutex);
      oov = out_of_volume;
      miss = missing;
    }
    for (const SimTool* tp : tools) {
      const SimTool& t = *tp;
      body.push_back(t.handle);
      if (!enabled.count(t.handle)) {
        body.push_back(static_cast<std::uint8_t>(ndi::HandleStatus::disabled));
        continue;
      }
      std::uint32_t ps = ndi::port_status::occupied | ndi::port_status::initialized | ndi::port_status::enabled;
      if (oov.count(t.handle)) ps |= ndi::port_status::out_of_volume;
      if (miss.count(t.handle)) {
        body.push_back(static_cast<std::uint8_t>(ndi::HandleStatus::missing));
        put_u32(body, ps);
        put_u32(body, frame);
        continue;
      }
      body.push_back(static_cast<std::uint8_t>(ndi::HandleStatus::valid));
      const Eigen::Isometry3d T = sim_noisy_pose(t, frame, config.noise_rms_mm, rng);
      const Eigen::Quaterniond q(T.rotation());
      const Eigen::Vector3d p = T.translation();
      put_f32(body, q.w());
      put_f32(body, q.x());
      put_f32(body, q.y());
      put_f32(body, q.z());
      put_f32(body, p.x());
      put_f32(body, p.y());
      put_f32(body, p.z());
      put_f32(body, config.rms_error_mm);
      put_u32(body, ps);
      put_u32(body, frame);
    }
    put_u16(body, 0);  // system status
    std::vector<std::uint8_t> out;
    put_u16(out, 0xA5C4);
    put_u16(out, static_cast<std::uint16_t>(body.size()));
    put_u16(out, ndi::crc16(std::span<const std::uint8_t>(out)));
    std::uint16_t crc = ndi::crc16(std::span<const std::uint8_t>(body));
    if (corrupt) crc = static_cast<std::uint16_t>(crc ^ 0x5555);
    out.insert(out.end(), body.begin(), body.end());
    put_u16(out, crc);
    return out;
  }
};

NdiSimulator::NdiSimulator(NdiSimulatorConfig config) : impl_(std::make_unique<Impl>()) {
  for (const SimTool& t : config.tools) {
    if (t.handle == 0 || t.period_frames <= 0.0) throw og::ArgumentError("NdiSimulator: tool handle must be non-zero and period positive");
  }
  std::set<std::uint8_t> seen;
  for (const SimTool& t : config.tools) seen.insert(t.handle);
  for (const SimTool& t : config.passive_tools) {
    if (t.handle == 0 || t.period_frames <= 0.0 || !seen.insert(t.handle).second) {
      throw og::ArgumentError("NdiSimulator: passive tool handles must be non-zero and unique, periods positive");
    }
  }
  if (config.tools.size() + config.passive_tools.size() > 255 || config.noise_rms_mm < 0.0 || !(config.frame_rate_hz >= 0.0)) {
    throw og::ArgumentError("NdiSimulator: at most 255 tools, noise >= 0, frame_rate_hz >= 0");
  }
  impl_->config = std::move(config);
  impl_->rng.seed(impl_->config.seed);
  impl_->wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (impl_->wake_fd < 0) throw og::IoError("NDI simulator", errno_text("eventfd"));
}

std::unique_ptr<NdiSimulator> NdiSimulator::open_pty(NdiSimulatorConfig config) {
  std::unique_ptr<NdiSimulator> sim(new NdiSimulator(std::move(config)));
  Impl& im = *sim->impl_;
  im.conn_fd = ::posix_openpt(O_RDWR | O_NOCTTY);
  if (im.conn_fd < 0) throw og::IoError("/dev/ptmx", errno_text("posix_openpt"));
  if (::grantpt(im.conn_fd) != 0 || ::unlockpt(im.conn_fd) != 0) throw og::IoError("/dev/ptmx", errno_text("grantpt/unlockpt"));
  const char* name = ::ptsname(im.conn_fd);
  if (name == nullptr) throw og::IoError("/dev/ptmx", errno_text("ptsname"));
  sim->slave_path_ = name;
  ::fcntl(im.conn_fd, F_SETFL, ::fcntl(im.conn_fd, F_GETFL) | O_NONBLOCK);
  sim->thread_ = std::thread([s = sim.get()] { s->run(); });
  return sim;
}

std::unique_ptr<NdiSimulator> NdiSimulator::listen_tcp(NdiSimulatorConfig config, std::uint16_t port) {
  std::unique_ptr<NdiSimulator> sim(new NdiSimulator(std::move(config)));
  Impl& im = *sim->impl_;
  im.tcp = true;
  im.listen_on(port);
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  ::getsockname(im.listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
  sim->port_ = ntohs(addr.sin_port);
  sim->thread_ = std::thread([s = sim.get()] { s->run(); });
  return sim;
}

NdiSimulator::~NdiSimulator() {
  impl_->stop.store(true);
  const std::uint64_t one = 1;
  (void)!::write(impl_->wake_fd, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
  close_fd(impl_->conn_fd);
  close_fd(impl_->listen_fd);
  close_fd(impl_->wake_fd);
}

void NdiSimulator::set_out_of_volume(std::uint8_t handle, bool out) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (out) {
    impl_->out_of_volume.insert(handle);
  } else {
    impl_->out_of_volume.erase(handle);
  }
}

void NdiSimulator::set_missing(std::uint8_t handle, bool missing) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (missing) {
    impl_->missing.insert(handle);
  } else {
    impl_->missing.erase(handle);
  }
}

void NdiSimulator::set_reply_observer(std::function<void(std::uint32_t, std::int64_t)> observer) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->observer = observer ? std::make_shared<const ReplyObserverFn>(std::move(observer)) : nullptr;
}

std::vector<std::uint8_t> NdiSimulator::rom_image(std::uint8_t handle) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  const auto it = impl_->roms.find(handle);
  if (it == impl_->roms.end()) return {};
  std::vector<std::uint8_t> out = it->second;
  while (!out.empty() && out.back() == 0) out.pop_back();
  return out;
}

void NdiSimulator::unplug() {
  const int before = impl_->done.load();
  impl_->request.store(1);
  const std::uint64_t one = 1;
  (void)!::write(impl_->wake_fd, &one, sizeof one);
  while (impl_->done.load() == before) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void NdiSimulator::replug() {
  if (!impl_->tcp) throw og::ArgumentError("NdiSimulator::replug: only TCP simulators can be re-plugged");
  const int before = impl_->done.load();
  impl_->request.store(2);
  const std::uint64_t one = 1;
  (void)!::write(impl_->wake_fd, &one, sizeof one);
  while (impl_->done.load() == before) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (!impl_->request_error.empty()) throw og::IoError("NDI simulator", impl_->request_error);
}

void NdiSimulator::run() {
  Impl& im = *impl_;
  auto handle_line = [&](std::string_view ln) {
    commands_.fetch_add(1);
    // "NAME:params<CRC4>" (CRC checked) or "NAME params" (no CRC).
    std::string name, params;
    const std::size_t colon = ln.find(':'), space = ln.find(' ');
    bool crc_ok = true;
    if (colon != std::string_view::npos && (space == std::string_view::npos || colon < space)) {
      if (ln.size() < colon + 5) {
        crc_ok = false;
      } else {
        const std::string_view body = ln.substr(0, ln.size() - 4);
        const std::string sent(ln.substr(ln.size() - 4));
        char* end = nullptr;
        const unsigned long v = std::strtoul(sent.c_str(), &end, 16);
        crc_ok = end == sent.c_str() + 4 && v == ndi::crc16(body);
        name = std::string(ln.substr(0, colon));
        params = std::string(body.substr(colon + 1));
      }
    } else {
      name = std::string(ln.substr(0, space));
      if (space != std::string_view::npos) params = std::string(ln.substr(space + 1));
    }
    if (drop_.load() > 0) {
      drop_.fetch_sub(1);
      return;
    }
    bool corrupt = false;
    if (corrupt_.load() > 0) {
      corrupt_.fetch_sub(1);
      corrupt = true;
    }
    bool truncate = false;
    if (truncate_.load() > 0) {
      truncate_.fetch_sub(1);
      truncate = true;
    }
    auto send = [&](std::vector<std::uint8_t> bytes) {
      if (truncate) bytes.resize(bytes.size() / 2);
      im.send(bytes);
    };
    auto reply = [&](const std::string& text) { send(im.ascii(text, corrupt)); };
    if (!crc_ok) return reply("ERROR04");
    auto handle_param = [&]() -> int {
      if (params.size() < 2) return -1;
      char* end = nullptr;
      const std::string h = params.substr(0, 2);
      const long v = std::strtol(h.c_str(), &end, 16);
      if (end != h.c_str() + 2) return -1;
      for (const SimTool* t : im.active())
        if (t->handle == v) return static_cast<int>(v);
      return -1;
    };
    auto is_passive = [&](std::uint8_t h) {
      for (const SimTool& t : im.config.passive_tools)
        if (t.handle == h) return true;
      return false;
    };
    if (name == "RESET") {
      im.initialised = im.tracking = false;
      im.inited.clear();
      im.enabled.clear();
      im.passive_allocated = 0;
      {
        std::lock_guard<std::mutex> lock(im.mutex);
        im.roms.clear();
      }
      return reply("RESET");
    }
    if (name == "INIT") {
      im.initialised = true;
      return reply("OKAY");
    }
    if (!im.initialised) return reply("ERROR0C");
    if (name == "COMM" || name == "PHF") return reply("OKAY");
    if (name == "PHSR") return reply(im.phsr(params.empty() ? 0U : static_cast<unsigned>(std::strtoul(params.c_str(), nullptr, 16))));
    if (name == "PHRQ") {
      if (im.passive_allocated >= im.config.passive_tools.size()) return reply("ERROR2E");
      return reply(hex(im.config.passive_tools[im.passive_allocated++].handle, 2));
    }
    if (name == "PVWR") {
      ndi::PvwrChunk chunk;
      try {
        chunk = ndi::parse_pvwr_params(params);
      } catch (const ndi::ReplyError&) {
        return reply("ERROR07");
      }
      if (handle_param() < 0 || !is_passive(chunk.handle)) return reply("ERROR08");
      if (chunk.address % ndi::kPvwrChunkBytes != 0 || chunk.address + chunk.bytes.size() > ndi::kMaxRomBytes) return reply("ERROR1F");
      {
        std::lock_guard<std::mutex> lock(im.mutex);
        std::vector<std::uint8_t>& rom = im.roms[chunk.handle];
        if (rom.size() < chunk.address + chunk.bytes.size()) rom.resize(chunk.address + chunk.bytes.size(), 0);
        std::copy(chunk.bytes.begin(), chunk.bytes.end(), rom.begin() + chunk.address);
      }
      return reply("OKAY");
    }
    if (name == "PINIT" || name == "PENA") {
      const int h = handle_param();
      if (h < 0) return reply("ERROR01");
      const auto hb = static_cast<std::uint8_t>(h);
      if (name == "PINIT") {
        if (is_passive(hb)) {
          std::lock_guard<std::mutex> lock(im.mutex);
          if (!im.roms.count(hb)) return reply("ERROR0D");
        }
        im.inited.insert(hb);
      } else {
        if (!im.inited.count(hb)) return reply("ERROR0E");
        im.enabled.insert(hb);
      }
      return reply("OKAY");
    }
    if (name == "TSTART") {
      im.tracking = true;
      im.tstart = std::chrono::steady_clock::now();
      return reply("OKAY");
    }
    if (name == "TSTOP") {
      im.tracking = false;
      return reply("OKAY");
    }
    if (name == "BX") {
      if (!im.tracking) return reply("ERROR0C");
      std::uint32_t frame = frame_.load() + 1;
      if (im.config.frame_rate_hz > 0.0) {
        const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - im.tstart).count();
        frame = 1U + static_cast<std::uint32_t>(std::floor(elapsed_s * im.config.frame_rate_hz));
      }
      frame_.store(frame);
      bx_.fetch_add(1);
      send(im.bx(frame, corrupt));
      const std::int64_t written_ns = host_now_ns();
      std::shared_ptr<const ReplyObserverFn> observer;
      {
        std::lock_guard<std::mutex> lock(im.mutex);
        observer = im.observer;
      }
      if (observer) (*observer)(frame, written_ns);
      return;
    }
    return reply("ERROR01");
  };

  while (!im.stop.load()) {
    const int req = im.request.exchange(0);
    if (req == 1) {
      close_fd(im.conn_fd);
      close_fd(im.listen_fd);
      im.done.fetch_add(1);
    } else if (req == 2) {
      im.request_error.clear();
      try {
        if (im.listen_fd < 0) im.listen_on(port_);
      } catch (const std::exception& e) {
        im.request_error = e.what();
      }
      im.done.fetch_add(1);
    }
    pollfd fds[2] = {{im.wake_fd, POLLIN, 0}, {-1, POLLIN, 0}};
    const bool accepting = im.tcp && im.conn_fd < 0 && im.listen_fd >= 0;
    fds[1].fd = accepting ? im.listen_fd : im.conn_fd;
    const int r = ::poll(fds, 2, 50);
    if (r < 0 && errno != EINTR) break;
    if (fds[0].revents & POLLIN) {
      std::uint64_t v = 0;
      (void)!::read(im.wake_fd, &v, sizeof v);
    }
    if (fds[1].fd < 0 || fds[1].revents == 0) continue;
    if (accepting) {
      im.conn_fd = ::accept4(im.listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      im.line.clear();
      continue;
    }
    std::uint8_t buf[512];
    const ssize_t n = ::read(im.conn_fd, buf, sizeof buf);
    if (n <= 0) {
      if (n < 0 && errno == EAGAIN) continue;
      if (im.tcp) {
        close_fd(im.conn_fd);  // client went away; accept the next one
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));  // pty slave closed (EIO): wait for a reopen
      }
      continue;
    }
    for (ssize_t i = 0; i < n; ++i) {
      const char c = static_cast<char>(buf[i]);
      if (c == '\r') {
        handle_line(im.line);
        im.line.clear();
      } else if (c != '\0' && c != '\n' && im.line.size() < 1024) {
        im.line.push_back(c);
      }
    }
  }
}

}  // namespace og::nav
