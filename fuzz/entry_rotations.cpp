// fuzz_rotations: the rotation-file parser (parse_rotations), the input as the file's text.
#include <cmath>

#include "fuzz_entries.hpp"
#include "fvr/geometry.hpp"

int fvr_fuzz_rotations(const std::uint8_t* data, std::size_t size) {
  return fvr::fuzz::guarded("fuzz_rotations", [&] {
    const auto views =
        fvr::parse_rotations({reinterpret_cast<const char*>(data), size}, "fuzz.txt");
    if (views.empty()) throw fvr::fuzz::Violation("fuzz_rotations: no views and no error");
    for (const fvr::Mat3& r : views) {
      try {
        fvr::validate_rotation(r, 1e-5);
      } catch (const fvr::Error& e) {
        throw fvr::fuzz::Violation(std::string("fuzz_rotations: accepted ") + e.what());
      }
    }
  });
}
