#pragma once
// Writing what the display path produced: frames (8-bit grey PNG, the same writer and
// atomic rename as fvr render), window screenshots (RGB PNG), turntables as an animated GIF
// (giflib) or an MP4 (the ffmpeg program, where present).
#include <string>
#include <vector>

namespace fvr::viewer {

struct GreyFrame {
  int width = 0, height = 0;
  std::vector<unsigned char> pixels;  ///< row 0 first (the top row)
};

void write_frame_png(const GreyFrame& f, const std::string& path);
/// Frames of one size as a looping animated GIF with a grey palette; written to a temporary
/// name and renamed into place.
void write_gif(const std::vector<GreyFrame>& frames, int fps, const std::string& path);
/// Frames as an H.264 MP4 through the ffmpeg program (padded to even sizes).
void write_mp4(const std::vector<GreyFrame>& frames, int fps, const std::string& path);
/// The ffmpeg program on PATH, or "" when there is none.
std::string find_ffmpeg();

}  // namespace fvr::viewer
