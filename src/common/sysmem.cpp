#include "common/sysmem.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include "fvr/error.hpp"

namespace fvr {

namespace {
std::size_t read_number_file(const char* path) {
  std::ifstream f(path);
  std::string s;
  if (!(f >> s) || s == "max") return std::numeric_limits<std::size_t>::max();
  try {
    return static_cast<std::size_t>(std::stoull(s));
  } catch (...) {
    return std::numeric_limits<std::size_t>::max();
  }
}
}  // namespace

std::size_t available_host_memory() {
  std::size_t avail = std::numeric_limits<std::size_t>::max();
  std::ifstream f("/proc/meminfo");
  std::string key;
  std::size_t kb;
  std::string unit;
  while (f >> key >> kb >> unit) {
    if (key == "MemAvailable:") {
      avail = kb * 1024;
      break;
    }
  }
  std::size_t limit = read_number_file("/sys/fs/cgroup/memory.max");
  std::size_t used = read_number_file("/sys/fs/cgroup/memory.current");
  if (limit != std::numeric_limits<std::size_t>::max() &&
      used != std::numeric_limits<std::size_t>::max() && limit > used)
    avail = std::min(avail, limit - used);
  if (const char* env = std::getenv("FVR_MEMORY_LIMIT")) {
    char* end = nullptr;
    unsigned long long v = std::strtoull(env, &end, 10);
    if (end != env) avail = std::min<std::size_t>(avail, v);
  }
  return avail;
}

std::string format_bytes(std::size_t bytes) {
  char buf[64];
  double b = static_cast<double>(bytes);
  if (b >= 1024.0 * 1024 * 1024)
    std::snprintf(buf, sizeof buf, "%.2f GiB", b / (1024.0 * 1024 * 1024));
  else if (b >= 1024.0 * 1024)
    std::snprintf(buf, sizeof buf, "%.1f MiB", b / (1024.0 * 1024));
  else if (b >= 1024.0)
    std::snprintf(buf, sizeof buf, "%.1f KiB", b / 1024.0);
  else
    std::snprintf(buf, sizeof buf, "%zu B", bytes);
  return buf;
}

void require_host_memory(std::size_t bytes, const std::string& what) {
  std::size_t avail = available_host_memory();
  if (bytes > avail)
    throw MemoryError(what + " needs " + format_bytes(bytes) + " of memory but only " +
                      format_bytes(avail) + " is available");
}

}  // namespace fvr
