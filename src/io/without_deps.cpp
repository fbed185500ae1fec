// Stand-ins for the readers and writers whose library this build leaves out (FVR_WITH_ITK,
// FVR_WITH_PUGIXML, FVR_WITH_PNG): each fails with one line naming the library and the option.
// read_volume and the writers check first (io_dispatch.cpp); these catch every other caller.
#include <string>
#include <string_view>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/io.hpp"
#include "fvr_config.hpp"
#include "io/io_common.hpp"
#include "io/vti_reader.hpp"

namespace fvr {
namespace detail {

#if !FVR_HAVE_ITK
Volume read_itk(const std::string& path, VolumeFileInfo*, bool,
                const std::function<void(const VolumeHeader&)>&) {
  throw FormatError(left_out_message(path, "reading this format", "ITK", "FVR_WITH_ITK"));
}

void write_itk(const std::string& path, int, const Dims3&, const Vec3&, const Vec3&, const Mat3&,
               const float*) {
  throw Error(left_out_message(path, "writing this format", "ITK", "FVR_WITH_ITK"));
}

bool itk_can_write(const std::string&) { return false; }
#endif

#if !FVR_HAVE_PUGIXML
Volume read_vti(const std::string& path, VolumeFileInfo*) {
  throw FormatError(
      left_out_message(path, "reading VTK XML (.vti)", "pugixml", "FVR_WITH_PUGIXML"));
}

Volume read_vti_buffer(std::string_view, const std::string& name, VolumeFileInfo*,
                       const std::function<void(const VolumeHeader&)>&) {
  throw FormatError(
      left_out_message(name, "reading VTK XML (.vti)", "pugixml", "FVR_WITH_PUGIXML"));
}
#endif

}  // namespace detail

#if !FVR_HAVE_PNG
void write_png(const std::vector<float>&, int, int, const std::string& path, int) {
  throw Error(detail::left_out_message(path, "PNG output", "libpng", "FVR_WITH_PNG"));
}

void write_png_rgb8(const std::vector<unsigned char>&, int, int, const std::string& path) {
  throw Error(detail::left_out_message(path, "PNG output", "libpng", "FVR_WITH_PNG"));
}
#endif

}  // namespace fvr
