// run_isolated: fork, run the work in the child, send its bytes (or its error) back through an
// anonymous memory file, and turn a child killed by a signal into an og::IoError.
#include "engine/isolated.h"

#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <new>
#include <string>

#include "engine/error.h"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define OG_ISOLATED_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define OG_ISOLATED_SANITIZED 1
#endif
#endif

namespace og {

namespace {

// The child's message: one tag byte, then length-prefixed fields.
enum Tag : char { kResult = 'R', kIoError = 'I', kArgumentError = 'A', kOutOfMemory = 'M', kOther = 'X' };

// The tag byte, then the texts.
std::string tagged(Tag tag, std::initializer_list<std::string> texts) {
  ResultWriter w;
  for (const std::string& t : texts) w.text(t);
  return std::string(1, tag).append(w.take());
}

bool write_all(int fd, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= std::size_t(w);
  }
  return true;
}

std::string signal_name(int sig) {
  const char* abbrev = ::sigabbrev_np(sig);
  const char* text = ::strsignal(sig);
  return std::string("signal ").append(std::to_string(sig)).append(abbrev ? std::string(", SIG").append(abbrev) : "")
      .append(text ? std::string(": ").append(text) : "");
}

[[noreturn]] void child_main(int fd, const std::function<std::string()>& work, const IsolationLimits& limits) {
  // A crash in the child ends the child, and only that: the handlers it inherited (a host's crash
  // reporter, libFuzzer's, a sanitizer's) would report it, or write their artifacts, as this
  // process's own. The parent names the signal.
  for (const int sig : {SIGSEGV, SIGBUS, SIGABRT, SIGFPE, SIGILL}) std::signal(sig, SIG_DFL);
#ifndef OG_ISOLATED_SANITIZED
  if (limits.memory_bytes > 0) {
    // On top of what the process maps already (a GUI with Mesa and a loaded case maps gigabytes
    // of address space it does not use), so that the cap bounds what `work` adds.
    std::size_t mapped = 0;
    if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
      unsigned long pages = 0;
      if (std::fscanf(f, "%lu", &pages) == 1) mapped = std::size_t(pages) * std::size_t(::sysconf(_SC_PAGESIZE));
      std::fclose(f);
    }
    const rlimit cap{rlim_t(mapped + limits.memory_bytes), rlim_t(mapped + limits.memory_bytes)};
    ::setrlimit(RLIMIT_AS, &cap);
  }
#else
  (void)limits;  // no cap under sanitizers (isolated.h)
#endif
  std::string message;
  try {
    std::string result = work();
    message.reserve(result.size() + 16);
    message.push_back(kResult);
    ResultWriter w;
    w.text(result);
    message.append(w.take());
  } catch (const IoError& e) {
    message = tagged(kIoError, {e.path(), e.what()});
  } catch (const ArgumentError& e) {
    message = tagged(kArgumentError, {e.what()});
  } catch (const std::bad_alloc&) {
    message = tagged(kOutOfMemory, {});
  } catch (const std::exception& e) {
    message = tagged(kOther, {e.what()});
  } catch (...) {
    message = tagged(kOther, {"unknown exception"});
  }
  const bool sent = write_all(fd, message.data(), message.size());
  ::close(fd);
  ::_exit(sent ? 0 : 3);
}

}  // namespace

bool isolation_caps_memory() {
#ifdef OG_ISOLATED_SANITIZED
  return false;
#else
  return true;
#endif
}

void ResultWriter::text(const std::string& s) {
  number(s.size());
  out_.append(s);
}
void ResultWriter::number(std::uint64_t n) { raw(&n, sizeof n); }
void ResultWriter::real(double d) { raw(&d, sizeof d); }
void ResultWriter::raw(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }

std::string ResultReader::text() {
  const std::uint64_t n = number();
  if (!ok_ || n > in_.size() - at_) {
    ok_ = false;
    return "";
  }
  std::string s = in_.substr(at_, std::size_t(n));
  at_ += std::size_t(n);
  return s;
}
std::uint64_t ResultReader::number() {
  std::uint64_t n = 0;
  raw(&n, sizeof n);
  return n;
}
double ResultReader::real() {
  double d = 0;
  raw(&d, sizeof d);
  return d;
}
void ResultReader::raw(void* p, std::size_t n) {
  if (!ok_ || at_ > in_.size() || n > in_.size() - at_) {
    ok_ = false;
    std::memset(p, 0, n);
    return;
  }
  std::memcpy(p, in_.data() + at_, n);
  at_ += n;
}

std::size_t default_isolation_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  const std::size_t gib = std::size_t(1) << 30;
  if (pages <= 0 || page <= 0) return 4 * gib;
  const std::size_t physical = std::size_t(pages) * std::size_t(page);
  return std::max(gib, physical / 4 * 3);
}

std::string run_isolated(const std::string& subject, const std::function<std::string()>& work, const IsolationLimits& limits) {
  // The child writes its message into an anonymous memory file, read here once it has ended: one
  // write and one read of the whole result, no reader racing the child, nothing on disk.
  const int fd = ::memfd_create("orthoguide-isolated", MFD_CLOEXEC);
  if (fd < 0) throw IoError(subject, std::string("cannot create the reader's result file: ").append(std::strerror(errno)));
  const pid_t child = ::fork();
  if (child < 0) {
    const int err = errno;
    ::close(fd);
    throw IoError(subject, std::string("cannot start the reader process: ").append(std::strerror(err)));
  }
  if (child == 0) child_main(fd, work, limits);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
  }
  std::string in;
  struct stat st {};
  if (::fstat(fd, &st) == 0 && st.st_size > 0) {
    in.resize(std::size_t(st.st_size));
    std::size_t got = 0;
    while (got < in.size()) {
      const ssize_t n = ::pread(fd, in.data() + got, in.size() - got, off_t(got));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      got += std::size_t(n);
    }
    in.resize(got);
  }
  ::close(fd);
  if (WIFSIGNALED(status))
    throw IoError(subject, std::string(limits.crash_message).append(" (").append(signal_name(WTERMSIG(status))).append(")"));

  ResultReader r(in, 1);
  switch (in.empty() ? '\0' : in[0]) {
    case kResult: {
      std::string result = r.text();
      if (r.ok() && WIFEXITED(status) && WEXITSTATUS(status) == 0) return result;
      break;
    }
    case kIoError: {
      const std::string path = r.text(), what = r.text();
      const std::string prefix = path + ": ";
      if (r.ok()) throw IoError(path, what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what);
      break;
    }
    case kArgumentError: {
      const std::string what = r.text();
      if (r.ok()) throw ArgumentError(what);
      break;
    }
    case kOutOfMemory:
      throw IoError(subject, "out of memory while reading (the reader process may take " + std::to_string(limits.memory_bytes >> 20) +
                                 " MiB more than this one; a corrupt file claiming huge sizes?)");
    case kOther: {
      const std::string what = r.text();
      if (r.ok()) throw IoError(subject, what);
      break;
    }
    default:
      break;
  }
  throw IoError(subject, std::string(limits.crash_message)
                             .append(" (the reader process ended with exit status ")
                             .append(std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1))
                             .append(" and no result)"));
}

}  // namespace og
