// NDI Combined API client: termios / TCP byte streams with poll() timeouts, and the session thread.
#include "navigation/ndi_device.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "engine/file_io.h"
#include "navigation/ndi_capi.h"

namespace og::nav {
namespace {

using Clock = std::chrono::steady_clock;

std::string errno_text(const char* what) { return std::string(what).append(": ").append(std::strerror(errno)); }

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left > 0 ? static_cast<int>(left) : 0;
}

// Waits for `events` on fd; true when ready, false on timeout. Throws IoError on poll failure.
bool wait_fd(int fd, short events, int timeout_ms, const std::string& name) {
  pollfd p{fd, events, 0};
  for (;;) {
    const int r = ::poll(&p, 1, timeout_ms);
    if (r > 0) return true;
    if (r == 0) return false;
    if (errno != EINTR) throw og::IoError(name, errno_text("poll"));
  }
}

void fd_write_all(int fd, std::span<const std::uint8_t> bytes, int timeout_ms, const std::string& name) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == ENOTSOCK) {
      const ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
      if (w > 0) {
        done += static_cast<std::size_t>(w);
        continue;
      }
      if (w < 0 && errno != EAGAIN && errno != EINTR) throw og::IoError(name, errno_text("write"));
    } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
      throw og::IoError(name, errno_text("send"));
    }
    if (!wait_fd(fd, POLLOUT, remaining_ms(deadline), name)) throw TimeoutError(name, "write timed out");
  }
}

std::size_t fd_read_some(int fd, std::span<std::uint8_t> out, int timeout_ms, const std::string& name) {
  if (!wait_fd(fd, POLLIN, timeout_ms, name)) return 0;
  for (;;) {
    const ssize_t n = ::read(fd, out.data(), out.size());
    if (n > 0) return static_cast<std::size_t>(n);
    if (n == 0) throw og::IoError(name, "connection closed by the device");
    if (errno == EINTR) continue;
    if (errno == EAGAIN) return 0;
    throw og::IoError(name, errno_text("read"));  // EIO: pty master closed (unplugged)
  }
}

speed_t speed_of(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 921600: return B921600;
    default: throw og::ArgumentError(std::string("unsupported baud rate ").append(std::to_string(baud)));
  }
}

// The COMM baud code of the Combined API (0 = 9600 ... 6 = 921600).
char comm_code(int baud) {
  switch (baud) {
    case 9600: return '0';
    case 19200: return '2';
    case 38400: return '3';
    case 57600: return '4';
    case 115200: return '5';
    case 921600: return '6';
    default: throw og::ArgumentError(std::string("baud rate ").append(std::to_string(baud)).append(" has no COMM code"));
  }
}

// Reads exactly out.size() bytes before `deadline`.
void read_exact(ByteStream& s, std::span<std::uint8_t> out, Clock::time_point deadline) {
  std::size_t got = 0;
  while (got < out.size()) {
    const std::size_t n = s.read_some(out.subspan(got), remaining_ms(deadline));
    if (n == 0) {
      throw TimeoutError(s.name(), std::string("reply timed out after ").append(std::to_string(got)).append(" bytes"));
    }
    got += n;
  }
}

// Two upper-case hex digits of a port handle.
std::string hex2(std::uint8_t v) {
  static constexpr char digits[] = "0123456789ABCDEF";
  return std::string{digits[v >> 4], digits[v & 0x0F]};
}

// Discards bytes already waiting (resynchronises after an error).
void drain(ByteStream& s) {
  std::uint8_t buf[256];
  for (int i = 0; i < 64 && s.read_some(buf, 0) > 0; ++i) {
  }
}

}  // namespace

// ---- SerialPort ----

SerialPort::SerialPort(std::string path, int baud) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw og::IoError(path_, errno_text("open"));
  termios tio{};
  if (::tcgetattr(fd_, &tio) != 0) {
    const std::string msg = errno_text("tcgetattr");
    ::close(fd_);
    throw og::IoError(path_, msg);
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (::tcsetattr(fd_, TCSANOW, &tio) != 0) {
    const std::string msg = errno_text("tcsetattr");
    ::close(fd_);
    throw og::IoError(path_, msg);
  }
  try {
    set_baud(baud);
  } catch (...) {
    ::close(fd_);
    throw;
  }
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) ::close(fd_);
}

void SerialPort::write_all(std::span<const std::uint8_t> bytes, int timeout_ms) { fd_write_all(fd_, bytes, timeout_ms, path_); }

std::size_t SerialPort::read_some(std::span<std::uint8_t> out, int timeout_ms) { return fd_read_some(fd_, out, timeout_ms, path_); }

void SerialPort::send_break() {
  if (::tcsendbreak(fd_, 0) != 0) throw og::IoError(path_, errno_text("tcsendbreak"));
}

void SerialPort::set_baud(int baud) {
  const speed_t speed = speed_of(baud);
  termios tio{};
  if (::tcgetattr(fd_, &tio) != 0) throw og::IoError(path_, errno_text("tcgetattr"));
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  if (::tcsetattr(fd_, TCSADRAIN, &tio) != 0) throw og::IoError(path_, errno_text("tcsetattr"));
}

// ---- TcpStream ----

TcpStream::TcpStream(const std::string& host, std::uint16_t port, int timeout_ms)
    : name_(std::string(host).append(":").append(std::to_string(port))) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const int gai = ::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res);
  if (gai != 0 || res == nullptr) throw og::IoError(name_, std::string("cannot resolve host: ").append(::gai_strerror(gai)));
  fd_ = ::socket(res->ai_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    ::freeaddrinfo(res);
    throw og::IoError(name_, errno_text("socket"));
  }
  const int r = ::connect(fd_, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  std::string problem;
  if (r != 0 && errno != EINPROGRESS) {
    problem = errno_text("connect");
  } else if (r != 0) {
    if (!wait_fd(fd_, POLLOUT, timeout_ms, name_)) {
      problem = "connect timed out";
    } else {
      int err = 0;
      socklen_t len = sizeof err;
      ::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len);
      if (err != 0) problem = std::string("connect: ").append(std::strerror(err));
    }
  }
  if (!problem.empty()) {
    ::close(fd_);
    fd_ = -1;
    throw og::IoError(name_, problem);
  }
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}

TcpStream::~TcpStream() {
  if (fd_ >= 0) ::close(fd_);
}

void TcpStream::write_all(std::span<const std::uint8_t> bytes, int timeout_ms) { fd_write_all(fd_, bytes, timeout_ms, name_); }

std::size_t TcpStream::read_some(std::span<std::uint8_t> out, int timeout_ms) { return fd_read_some(fd_, out, timeout_ms, name_); }

// ---- replies ----

std::string read_ascii_reply(ByteStream& stream, int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  std::string reply;
  std::uint8_t b = 0;
  while (reply.size() < 4096) {
    const std::size_t n = stream.read_some(std::span<std::uint8_t>(&b, 1), remaining_ms(deadline));
    if (n == 0) {
      throw TimeoutError(stream.name(), std::string("reply timed out after ").append(std::to_string(reply.size())).append(" bytes"));
    }
    reply.push_back(static_cast<char>(b));
    if (b == '\r') return reply;
  }
  throw og::IoError(stream.name(), "ASCII reply longer than 4096 bytes");
}

std::vector<std::uint8_t> read_bx_reply(ByteStream& stream, int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  std::vector<std::uint8_t> reply(6);
  read_exact(stream, std::span<std::uint8_t>(reply).first(1), deadline);
  if (reply[0] != 0xC4) {  // not the 0xA5C4 start: an ASCII reply ("ERRORxx...CR")
    std::string text(1, static_cast<char>(reply[0]));
    if (reply[0] != '\r') text += read_ascii_reply(stream, remaining_ms(deadline));
    return {text.begin(), text.end()};
  }
  read_exact(stream, std::span<std::uint8_t>(reply).subspan(1, 5), deadline);
  const std::size_t body = static_cast<std::size_t>(reply[2]) | (static_cast<std::size_t>(reply[3]) << 8);
  reply.resize(6 + body + 2);
  read_exact(stream, std::span<std::uint8_t>(reply).subspan(6), deadline);
  return reply;
}

// ---- NdiClient ----

NdiClient::NdiClient(Opener opener, NdiClientConfig config, std::string description)
    : opener_(std::move(opener)), config_(std::move(config)), description_(std::move(description)) {
  if (!opener_) throw og::ArgumentError("NdiClient: no stream opener");
  if (config_.reply_timeout_ms <= 0 || config_.max_consecutive_errors <= 0) {
    throw og::ArgumentError("NdiClient: reply_timeout_ms and max_consecutive_errors must be positive");
  }
  if (config_.comm_baud != 0) (void)comm_code(config_.comm_baud);
  if (config_.full_ring_wait_ms < 0) throw og::ArgumentError("NdiClient: full_ring_wait_ms must be >= 0");
  if (!(config_.nominal_frame_rate_hz > 0.0)) throw og::ArgumentError("NdiClient: nominal_frame_rate_hz must be positive");
  for (const auto& [tool, path] : config_.rom_files) {
    if (tool.empty() || path.empty()) throw og::ArgumentError("NdiClient: a passive tool needs a name and a .rom path");
  }
}

NdiClient::~NdiClient() { stop(); }

void NdiClient::start() {
  if (thread_.joinable()) return;
  stop_.store(false);
  thread_ = std::thread([this] { run(); });
}

void NdiClient::stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

NdiClientStats NdiClient::stats() const {
  NdiClientStats s;
  s.frames = frames_.load();
  s.samples = samples_.load();
  s.dropped = ring_.dropped();
  s.crc_errors = crc_errors_.load();
  s.timeouts = timeouts_.load();
  s.other_errors = other_errors_.load();
  s.lost_contact = lost_contact_.load();
  s.sessions = sessions_.load();
  return s;
}

std::string NdiClient::last_error() const {
  std::lock_guard<std::mutex> lock(error_mutex_);
  return last_error_;
}

void NdiClient::note_error(const std::string& what) {
  std::lock_guard<std::mutex> lock(error_mutex_);
  last_error_ = what;
}

std::string NdiClient::raw_command(ByteStream& s, const std::string& line) {
  const std::string cmd = ndi::format_command_line(line);
  s.write_all(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(cmd.data()), cmd.size()), config_.reply_timeout_ms);
  return read_ascii_reply(s, config_.reply_timeout_ms);
}

std::string NdiClient::command(ByteStream& s, const std::string& line) { return ndi::check_ascii_reply(raw_command(s, line)); }

void NdiClient::initialise(ByteStream& s) {
  bool reset = false;
  if (s.is_serial()) {
    s.send_break();
    try {
      reset = ndi::check_ascii_reply(read_ascii_reply(s, config_.break_reply_timeout_ms)) == "RESET";
    } catch (const og::IoError&) {
      drain(s);
    }
    if (reset) s.set_baud(9600);  // a reset device talks 9600 8N1 again
  }
  if (!reset && command(s, "RESET 0") != "RESET") throw ndi::ReplyError(ndi::ReplyProblem::malformed, "RESET not acknowledged");
  if (command(s, "INIT ") != "OKAY") throw ndi::ReplyError(ndi::ReplyProblem::malformed, "INIT not acknowledged");
  if (s.is_serial() && config_.comm_baud != 0 && config_.comm_baud != 9600) {
    if (command(s, std::string("COMM ").append(1, comm_code(config_.comm_baud)).append("0000")) != "OKAY") {
      throw ndi::ReplyError(ndi::ReplyProblem::malformed, "COMM not acknowledged");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));  // the device switches after its reply
    s.set_baud(config_.comm_baud);
  }
  // Free handles that need it, then initialise and enable every handle not yet initialised.
  for (const ndi::PortHandle& h : ndi::parse_phsr_reply(raw_command(s, "PHSR 01"))) {
    if (command(s, std::string("PHF ").append(hex2(h.handle))) != "OKAY") throw ndi::ReplyError(ndi::ReplyProblem::malformed, "PHF refused");
  }
  handles_.clear();
  handle_names_.clear();
  for (const auto& [tool, path] : config_.rom_files) load_passive_tool(s, tool, path);
  const std::size_t passive = handles_.size();
  for (const ndi::PortHandle& h : ndi::parse_phsr_reply(raw_command(s, "PHSR 02"))) handles_.push_back(h.handle);
  for (std::size_t i = passive; i < handles_.size(); ++i) {
    const std::string hx = hex2(handles_[i]);
    if (command(s, std::string("PINIT ").append(hx)) != "OKAY") throw ndi::ReplyError(ndi::ReplyProblem::malformed, "PINIT refused");
    if (command(s, std::string("PENA ").append(hx).append("D")) != "OKAY") throw ndi::ReplyError(ndi::ReplyProblem::malformed, "PENA refused");
    const std::size_t wired = i - passive;
    handle_names_.push_back(wired < config_.tool_names.size() ? config_.tool_names[wired] : std::string("port_").append(hx));
  }
  last_frames_.assign(handles_.size(), 0);
  if (command(s, "TSTART ") != "OKAY") throw ndi::ReplyError(ndi::ReplyProblem::malformed, "TSTART not acknowledged");
}

void NdiClient::load_passive_tool(ByteStream& s, const std::string& tool, const std::string& rom_path) {
  const std::string rom = og::read_whole_file(rom_path);  // IoError naming the path
  const std::string what = std::string("passive tool '").append(tool).append("' (").append(rom_path).append(")");
  if (rom.empty()) throw og::ArgumentError(std::string(what).append(": the .rom file is empty"));
  if (rom.size() > ndi::kMaxRomBytes) {
    throw og::ArgumentError(std::string(what).append(": the .rom file has ").append(std::to_string(rom.size()))
                                .append(" bytes, the device accepts at most ").append(std::to_string(ndi::kMaxRomBytes)));
  }
  const auto step = [&](const char* name, auto&& fn) {
    try {
      return fn();
    } catch (const TimeoutError&) {
      throw;  // the stream's own message; counted as lost contact like any initialisation failure
    } catch (const ndi::ReplyError& e) {
      throw ndi::ReplyError(e.problem(), std::string(what).append(": ").append(name).append(": ").append(e.what()), e.device_code());
    }
  };
  const std::uint8_t handle = step("PHRQ", [&] { return ndi::parse_phrq_reply(raw_command(s, std::string(ndi::kPhrqPassiveLine))); });
  const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(rom.data()), rom.size());
  for (const std::string& line : ndi::format_pvwr_lines(handle, bytes)) {
    step("PVWR", [&] { ndi::expect_okay(raw_command(s, line)); return 0; });
  }
  const std::string hx = hex2(handle);
  step("PINIT", [&] { ndi::expect_okay(raw_command(s, std::string("PINIT ").append(hx))); return 0; });
  step("PENA", [&] { ndi::expect_okay(raw_command(s, std::string("PENA ").append(hx).append("D"))); return 0; });
  handles_.push_back(handle);
  handle_names_.push_back(tool);
}

bool NdiClient::track_once(ByteStream& s) {
  const std::uint16_t options = ndi::bx_option::transforms | ndi::bx_option::not_normally_reported;
  const std::string cmd = ndi::format_command_line("BX 0801");
  s.write_all(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(cmd.data()), cmd.size()), config_.reply_timeout_ms);
  const std::vector<std::uint8_t> bytes = read_bx_reply(s, config_.reply_timeout_ms);
  const std::int64_t host_ns = host_now_ns();
  const ndi::BxReply reply = ndi::parse_bx_reply(bytes, options);
  frames_.fetch_add(1);
  bool fresh = false;
  for (const ndi::BxToolRecord& rec : reply.tools) {
    TrackerSample sample;
    std::string name = std::string("port_").append(std::to_string(rec.handle));
    std::size_t index = handles_.size();
    for (std::size_t i = 0; i < handles_.size(); ++i) {
      if (handles_[i] == rec.handle) {
        name = handle_names_[i];
        index = i;
      }
    }
    if (rec.frame_number != 0 && index < last_frames_.size()) {
      if (last_frames_[index] == rec.frame_number) continue;  // the camera has no new frame yet
      last_frames_[index] = rec.frame_number;
    }
    sample.set_tool_name(name);
    sample.host_time_ns = host_ns;
    sample.device_frame = rec.frame_number;
    sample.device_time_s = static_cast<double>(rec.frame_number) / config_.nominal_frame_rate_hz;
    switch (rec.status) {
      case ndi::HandleStatus::valid:
        sample.status = ToolStatus::Ok;
        sample.set_T_tracker_tool(rec.T_tracker_tool().matrix());
        sample.marker_rms_mm = rec.rms_error_mm;
        break;
      case ndi::HandleStatus::missing: sample.status = ToolStatus::Missing; break;
      case ndi::HandleStatus::disabled: sample.status = ToolStatus::Disabled; break;
    }
    if (rec.status != ndi::HandleStatus::disabled) {
      if (rec.port_status & ndi::port_status::out_of_volume) {
        sample.status = ToolStatus::OutOfVolume;
      } else if (rec.port_status & ndi::port_status::partially_out_of_volume) {
        sample.status = ToolStatus::PartiallyOutOfVolume;
      }
    }
    fresh = true;
    if (ring_.try_push(sample)) samples_.fetch_add(1);
  }
  return fresh;
}

void NdiClient::run() {
  std::unique_ptr<ByteStream> stream;
  int consecutive = 0;
  auto lose_contact = [&](const std::string& why) {
    note_error(std::string("lost contact: ").append(why));
    lost_contact_.fetch_add(1);
    state_.store(NdiState::LostContact);
    stream.reset();
    consecutive = 0;
  };
  auto pause = [&](int ms) {
    const auto until = Clock::now() + std::chrono::milliseconds(ms);
    while (!stop_.load() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  };
  while (!stop_.load()) {
    if (!stream) {
      if (state_.load() != NdiState::LostContact) state_.store(NdiState::Connecting);
      try {
        stream = opener_();
        initialise(*stream);
        sessions_.fetch_add(1);
        consecutive = 0;
        state_.store(NdiState::Tracking);
      } catch (const std::exception& e) {
        const bool lost = state_.load() == NdiState::LostContact;
        note_error(lost ? std::string("lost contact; reconnecting: ").append(e.what()) : std::string(e.what()));
        stream.reset();
        if (state_.load() == NdiState::Tracking) state_.store(NdiState::LostContact);
        pause(config_.retry_delay_ms);
      }
      continue;
    }
    if (config_.full_ring_wait_ms > 0) {  // back off while the consumer catches up
      const std::size_t room = std::max<std::size_t>(handles_.size(), 1);
      const auto until = Clock::now() + std::chrono::milliseconds(config_.full_ring_wait_ms);
      while (!stop_.load() && ring_.size_approx() + room > Ring::capacity() && Clock::now() < until)
        std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
    try {
      const bool fresh = track_once(*stream);
      consecutive = 0;
      if (config_.poll_interval_ms > 0) {
        pause(config_.poll_interval_ms);
      } else if (!fresh) {
        // The camera had no new frame: wait a quarter of its frame period before asking again
        // rather than polling flat out (a 400 Hz Vega answered ~18 000 BX/s without this).
        std::this_thread::sleep_for(std::chrono::duration<double>(0.25 / config_.nominal_frame_rate_hz));
      }
    } catch (const ndi::ReplyError& e) {
      (e.problem() == ndi::ReplyProblem::bad_crc ? crc_errors_ : other_errors_).fetch_add(1);
      note_error(e.what());
      drain(*stream);
      if (++consecutive >= config_.max_consecutive_errors) lose_contact(e.what());
    } catch (const TimeoutError& e) {
      timeouts_.fetch_add(1);
      note_error(e.what());
      drain(*stream);
      if (++consecutive >= config_.max_consecutive_errors) lose_contact(e.what());
    } catch (const std::exception& e) {  // closed stream / read error: contact is gone now
      lose_contact(e.what());
    }
  }
  if (stream) {
    try {
      (void)command(*stream, "TSTOP ");
    } catch (const std::exception&) {
    }
  }
  state_.store(NdiState::Stopped);
}

}  // namespace og::nav
