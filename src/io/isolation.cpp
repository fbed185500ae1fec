// The child-process reader: one fork per read, a socket pair for the header, the go-ahead and
// the voxels, a pipe for whatever the child's libraries print.
//
// Protocol (child -> parent): 'H' + header, then waits for one byte ('G' go on, 'S' stop);
// 'V' + final header + voxel count, then the voxels as raw float32; or 'E' + error class +
// message. Every frame is [type:1][payload length:8][payload].
#include "io/isolation.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <new>
#include <string_view>
#include <vector>

#include "common/sysmem.hpp"
#include "fvr/error.hpp"
#include "io/io_common.hpp"

namespace fvr::detail {

std::mutex& itk_mutex() {
  static std::mutex m;
  return m;
}

namespace {

using Clock = std::chrono::steady_clock;

// ---- serialisation ----------------------------------------------------------------------------

struct Out {
  std::string bytes;
  void u64(std::uint64_t v) { bytes.append(reinterpret_cast<const char*>(&v), sizeof v); }
  void f64(double v) { bytes.append(reinterpret_cast<const char*>(&v), sizeof v); }
  void str(const std::string& s) {
    u64(s.size());
    bytes += s;
  }
};

struct In {
  std::string_view rest;
  void need(std::size_t n) {
    if (rest.size() < n) throw Error("reader child sent a malformed message");
  }
  std::uint64_t u64() {
    std::uint64_t v;
    need(sizeof v);
    std::memcpy(&v, rest.data(), sizeof v);
    rest.remove_prefix(sizeof v);
    return v;
  }
  double f64() {
    double v;
    need(sizeof v);
    std::memcpy(&v, rest.data(), sizeof v);
    rest.remove_prefix(sizeof v);
    return v;
  }
  std::string str() {
    const std::uint64_t n = u64();
    need(n);
    std::string s(rest.substr(0, n));
    rest.remove_prefix(n);
    return s;
  }
};

void put_header(Out& o, const VolumeHeader& h) {
  o.str(h.info.format);
  o.str(h.info.component_type);
  o.u64(static_cast<std::uint64_t>(h.info.components));
  o.u64(h.info.files.size());
  for (const std::string& f : h.info.files) o.str(f);
  for (std::int64_t d : h.dims) o.u64(static_cast<std::uint64_t>(d));
  for (double x : h.spacing) o.f64(x);
  for (double x : h.origin) o.f64(x);
  for (double x : h.direction) o.f64(x);
}

VolumeHeader get_header(In& in) {
  VolumeHeader h;
  h.info.format = in.str();
  h.info.component_type = in.str();
  h.info.components = static_cast<int>(in.u64());
  const std::uint64_t nf = in.u64();
  if (nf > (1u << 24)) throw Error("reader child sent a malformed message");
  for (std::uint64_t i = 0; i < nf; ++i) h.info.files.push_back(in.str());
  for (std::int64_t& d : h.dims) d = static_cast<std::int64_t>(in.u64());
  for (double& x : h.spacing) x = in.f64();
  for (double& x : h.origin) x = in.f64();
  for (double& x : h.direction) x = in.f64();
  return h;
}

enum class Kind : unsigned char { error, file, format, argument, memory };

[[noreturn]] void rethrow(Kind k, const std::string& m) {
  switch (k) {
    case Kind::file:
      throw FileError(m);
    case Kind::format:
      throw FormatError(m);
    case Kind::argument:
      throw ArgumentError(m);
    case Kind::memory:
      throw MemoryError(m);
    case Kind::error:
      break;
  }
  throw Error(m);
}

// ---- the child's side -------------------------------------------------------------------------

// Writes everything or ends the child: a parent that went away has nothing more to hear.
void child_send(int fd, const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::send(fd, p, n, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) ::_exit(3);
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

void child_frame(int fd, char type, const std::string& payload) {
  std::string f(1, type);
  const std::uint64_t n = payload.size();
  f.append(reinterpret_cast<const char*>(&n), sizeof n);
  f += payload;
  child_send(fd, f.data(), f.size());
}

[[noreturn]] void child_main(int sock, int err_fd, const ReadJob& job) {
  // The library's chatter goes to the parent, which folds it into its error line.
  ::dup2(err_fd, STDOUT_FILENO);
  ::dup2(err_fd, STDERR_FILENO);
  if (err_fd > STDERR_FILENO) ::close(err_fd);
  // A parent that dies (or is killed) takes the child with it.
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  // Signals the parent blocked (the CLI waits for SIGINT/SIGTERM on a thread) act again here.
  sigset_t none;
  sigemptyset(&none);
  ::pthread_sigmask(SIG_SETMASK, &none, nullptr);
  // No core dumps from a reader that crashes on a hostile file.
  const rlimit no_core{0, 0};
  ::setrlimit(RLIMIT_CORE, &no_core);

  auto send_error = [&](Kind k, const std::string& m) {
    std::string p(1, static_cast<char>(k));
    p += m;
    child_frame(sock, 'E', p);
  };
  try {
    VolumeFileInfo info;
    HeaderHook hook = [&](const VolumeHeader& h) {
      Out o;
      put_header(o, h);
      child_frame(sock, 'H', o.bytes);
      char go = 0;
      for (;;) {
        const ssize_t r = ::recv(sock, &go, 1, 0);
        if (r < 0 && errno == EINTR) continue;
        if (r != 1 || go != 'G') ::_exit(0);  // the parent stopped the read
        break;
      }
    };
    Volume v = job(hook, &info);
    const VolumeHeader h = header_of(v, info);
    Out o;
    put_header(o, h);
    o.u64(v.data.size());
    o.u64(reinterpret_cast<std::uintptr_t>(v.data.data()));
    child_frame(sock, 'V', o.bytes);
    // The parent copies the voxels straight out of this process ('D' when done) or, where the
    // system does not let it, asks for them through the socket ('R').
    char how = 0;
    for (;;) {
      const ssize_t r = ::recv(sock, &how, 1, 0);
      if (r < 0 && errno == EINTR) continue;
      if (r != 1) ::_exit(0);
      break;
    }
    if (how == 'R')
      child_send(sock, v.data.data(), v.data.size() * sizeof(float));
    else
      for (char done; ::recv(sock, &done, 1, 0) > 0;) {  // wait until the parent lets go
      }
  } catch (const FileError& e) {
    send_error(Kind::file, e.what());
  } catch (const FormatError& e) {
    send_error(Kind::format, e.what());
  } catch (const ArgumentError& e) {
    send_error(Kind::argument, e.what());
  } catch (const MemoryError& e) {
    send_error(Kind::memory, e.what());
  } catch (const Error& e) {
    send_error(Kind::error, e.what());
  } catch (const std::bad_alloc&) {
    send_error(Kind::memory, "out of memory while reading");
  } catch (const std::exception& e) {
    send_error(Kind::format, one_line(e.what()));
  } catch (...) {
    send_error(Kind::format, "the reader failed with an unknown exception");
  }
  ::_exit(0);
}

// ---- the parent's side ------------------------------------------------------------------------

// The child and its channels; the destructor kills and reaps a child still running.
class Child {
 public:
  Child(std::string path, std::string format)
      : path_(std::move(path)), format_(std::move(format)) {}
  ~Child() {
    if (sock_ >= 0) ::close(sock_);
    if (err_ >= 0) ::close(err_);
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int st;
      while (::waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
      }
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  // False when the system cannot fork (the caller then reads in-process).
  bool start(const ReadJob& job) {
    int sv[2], ep[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) return false;
    if (::pipe2(ep, O_CLOEXEC) != 0) {
      ::close(sv[0]);
      ::close(sv[1]);
      return false;
    }
    pid_t pid;
    {
      std::lock_guard<std::mutex> lock(itk_mutex());
      pid = ::fork();
    }
    if (pid < 0) {
      for (int fd : {sv[0], sv[1], ep[0], ep[1]}) ::close(fd);
      return false;
    }
    if (pid == 0) {
      ::close(sv[0]);
      ::close(ep[0]);
      child_main(sv[1], ep[1], job);
    }
    pid_ = pid;
    ::close(sv[1]);
    ::close(ep[1]);
    sock_ = sv[0];
    err_ = ep[0];
    return true;
  }

  void set_deadline(Clock::time_point t, double budget_s) {
    deadline_ = t;
    budget_s_ = budget_s;
  }

  // Receives exactly n bytes, draining the child's terminal output meanwhile.
  void recv(void* data, std::size_t n) {
    char* p = static_cast<char*>(data);
    while (n > 0) {
      wait_readable();
      const ssize_t r = ::recv(sock_, p, n, 0);
      if (r < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (r <= 0) died();
      p += r;
      n -= static_cast<std::size_t>(r);
    }
  }

  // One frame: its type and payload (payloads other than voxels are small).
  char frame(std::string& payload) {
    char type;
    std::uint64_t n;
    recv(&type, 1);
    recv(&n, sizeof n);
    if (n > (std::uint64_t{1} << 30))
      throw Error(path_ + ": reader child sent a malformed message");
    payload.resize(n);
    if (n) recv(payload.data(), n);
    return type;
  }

  void send(char c) { (void)::send(sock_, &c, 1, MSG_NOSIGNAL); }

  // Copies the child's voxels with one memcpy-speed system call (the child is ours, so the
  // kernel allows it); false where it does not (e.g. a seccomp filter), with nothing copied
  // that matters: the caller then streams them.
  bool copy_from(std::uint64_t address, void* dst, std::size_t n) {
    char* p = static_cast<char*>(dst);
    std::size_t done = 0;
    while (done < n) {
      const std::size_t chunk = std::min<std::size_t>(n - done, std::size_t{1} << 30);
      iovec local{p + done, chunk};
      iovec remote{reinterpret_cast<void*>(static_cast<std::uintptr_t>(address + done)), chunk};
      const ssize_t r = ::process_vm_readv(pid_, &local, 1, &remote, 1, 0);
      if (r <= 0) return false;
      done += static_cast<std::size_t>(r);
    }
    return true;
  }

  // Waits for the child to end after its last message, so no zombie is left.
  void reap() {
    ::close(sock_);
    sock_ = -1;
    int st;
    while (::waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
  }

 private:
  void wait_readable() {
    for (;;) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline_ - Clock::now());
      if (left.count() <= 0) timed_out();
      pollfd fds[2] = {{sock_, POLLIN, 0}, {err_, POLLIN, 0}};
      const int nfds = err_ >= 0 ? 2 : 1;
      const int r = ::poll(fds, nfds, static_cast<int>(std::min<long long>(left.count(), 1000)));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw FileError(path_ + ": cannot wait for the reader: " + std::strerror(errno));
      if (nfds == 2 && (fds[1].revents & (POLLIN | POLLHUP))) drain_output();
      if (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) return;
    }
  }

  void drain_output() {
    char buf[4096];
    const ssize_t r = ::read(err_, buf, sizeof buf);
    if (r <= 0) {
      ::close(err_);
      err_ = -1;
      return;
    }
    output_.append(buf, static_cast<std::size_t>(r));
    constexpr std::size_t kKeep = 8192;  // the last lines say why
    if (output_.size() > 2 * kKeep) output_.erase(0, output_.size() - kKeep);
  }

  // The last line the child's libraries printed, without source paths and object addresses.
  std::string library_said() const {
    std::string s = output_;
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    const auto nl = s.find_last_of('\n');
    if (nl != std::string::npos) s = s.substr(nl + 1);
    return clean_library_message(s);
  }

  [[noreturn]] void timed_out() {
    ::kill(pid_, SIGKILL);
    std::string m = path_ + ": reading the " + format_ + " file took longer than " +
                    std::to_string(static_cast<long long>(budget_s_ + 0.5)) +
                    " s and was stopped: the file is malformed (or give a longer read timeout)";
    throw FormatError(m);
  }

  [[noreturn]] void died() {
    int st = 0;
    while (::waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    while (err_ >= 0) drain_output();
    std::string m = path_ + ": the " + format_ + " reader ";
    if (WIFSIGNALED(st)) {
      const int sig = WTERMSIG(st);
      const char* name = sig == SIGSEGV   ? "SIGSEGV"
                         : sig == SIGABRT ? "SIGABRT"
                         : sig == SIGFPE  ? "SIGFPE"
                         : sig == SIGBUS  ? "SIGBUS"
                         : sig == SIGKILL ? "SIGKILL, out of memory?"
                                          : "a signal";
      m += "crashed on this file (" + std::string(name) + "): it is malformed or unsupported";
    } else {
      m += "stopped without a result (exit " + std::to_string(WEXITSTATUS(st)) +
           "): the file is malformed or unsupported";
    }
    const std::string said = library_said();
    if (!said.empty()) m += "; the library said: " + said;
    throw FormatError(m);
  }

  std::string path_, format_;
  pid_t pid_ = -1;
  int sock_ = -1, err_ = -1;
  Clock::time_point deadline_ = Clock::now();
  double budget_s_ = 0;
  std::string output_;
};

double budget_for(const ReadOptions& o, std::uint64_t bytes) {
  if (o.timeout_s > 0) return o.timeout_s;
  return 30.0 + static_cast<double>(bytes) / 50e6;
}

}  // namespace

Volume read_in_child(const std::string& path, const std::string& format, const ReadJob& job,
                     VolumeFileInfo* info, const ReadOptions& options) {
  VolumeFileInfo local;
  if (!info) info = &local;
  Child child(path, format);
  if (!child.start(job)) {
    // No fork (e.g. no memory to commit a copy): read here, still behind the header checks.
    std::lock_guard<std::mutex> lock(itk_mutex());
    return job(options.on_header ? options.on_header : HeaderHook([](const VolumeHeader&) {}),
               info);
  }
  const auto t0 = Clock::now();
  std::uint64_t input_bytes = 0;
  {
    std::error_code ec;
    const auto sz = std::filesystem::file_size(path, ec);
    if (!ec) input_bytes = sz;
  }
  double budget = budget_for(options, input_bytes);
  child.set_deadline(
      t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(budget)),
      budget);

  std::string payload;
  for (;;) {
    const char type = child.frame(payload);
    In in{payload};
    if (type == 'E') {
      if (payload.empty()) throw FormatError(path + ": the reader failed");
      const Kind k = static_cast<Kind>(payload[0]);
      child.reap();
      rethrow(k, one_line(payload.substr(1)));
    }
    if (type == 'H') {
      const VolumeHeader h = get_header(in);
      try {
        if (options.on_header) options.on_header(h);
      } catch (...) {
        child.send('S');
        throw;
      }
      // The voxels of the header's size get their share of the budget.
      std::uint64_t n = 1;
      for (std::int64_t d : h.dims) n *= static_cast<std::uint64_t>(std::max<std::int64_t>(d, 1));
      if (options.timeout_s <= 0) {
        budget = budget_for(options, std::max<std::uint64_t>(input_bytes, n * 4));
        child.set_deadline(
            t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(budget)),
            budget);
      }
      child.send('G');
      continue;
    }
    if (type == 'V') {
      const VolumeHeader h = get_header(in);
      const std::uint64_t n = in.u64();
      Volume v;
      v.dims = h.dims;
      v.spacing = h.spacing;
      v.origin = h.origin;
      v.direction = h.direction;
      const std::size_t expect = checked_voxel_count(v.dims, sizeof(float), path);
      if (n != expect) throw FormatError(path + ": the reader returned a wrong voxel count");
      const std::uint64_t address = in.u64();
      require_host_memory(n * sizeof(float), "volume " + path + " (" + dims_string(v.dims) + ")");
      v.data.resize(n);
      if (child.copy_from(address, v.data.data(), n * sizeof(float))) {
        child.send('D');
      } else {
        child.send('R');
        child.recv(v.data.data(), n * sizeof(float));
      }
      child.reap();
      *info = h.info;
      return v;
    }
    throw FormatError(path + ": reader child sent a malformed message");
  }
}

}  // namespace fvr::detail
