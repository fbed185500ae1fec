#include "cli/progress.hpp"

#include <cstdio>

namespace fvr::cli {

Progress::Progress(bool enabled, std::size_t total, std::string what)
    : enabled_(enabled && total > 0),
      total_(total),
      what_(std::move(what)),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {
  if (enabled_) draw(0);
}

Progress::~Progress() { finish(); }

void Progress::update(std::size_t done) {
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  // Redraw at most ten times a second, but always show completion.
  if (done < total_ && now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  draw(done);
}

void Progress::finish() {
  if (!open_) return;
  std::fputc('\n', stderr);
  std::fflush(stderr);
  open_ = false;
}

void Progress::draw(std::size_t done) {
  constexpr int kWidth = 30;
  const double frac = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
  const int filled = static_cast<int>(frac * kWidth + 0.5);
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(kWidth, '.');
  std::fprintf(stderr, "\r[%s] %zu/%zu %s  %.1f s", bar.c_str(), done, total_, what_.c_str(), secs);
  if (done > 0 && done < total_)
    std::fprintf(stderr, ", %.0f s left ",
                 secs / static_cast<double>(done) * static_cast<double>(total_ - done));
  else
    std::fputs("          ", stderr);  // clears the tail of a longer previous line
  std::fflush(stderr);
  open_ = true;
}

}  // namespace fvr::cli
