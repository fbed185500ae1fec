#pragma once
// A one-line progress bar on stderr for long multi-view renders.
#include <chrono>
#include <cstddef>
#include <string>

namespace fvr::cli {

class Progress {
 public:
  /// Draws nothing unless `enabled`. `what` names the units, e.g. "views".
  Progress(bool enabled, std::size_t total, std::string what);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void update(std::size_t done);
  /// Ends the line (also done by the destructor), leaving the final state visible.
  void finish();

 private:
  void draw(std::size_t done);

  bool enabled_;
  bool open_ = false;
  std::size_t total_;
  std::string what_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace fvr::cli
