#include "viewer/frames.hpp"

#include <gif_lib.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <sstream>

#include "fvr/error.hpp"
#include "fvr/io.hpp"

namespace fvr::viewer {

namespace {

void check_frames(const std::vector<GreyFrame>& frames, const std::string& path) {
  if (frames.empty()) throw ArgumentError(path + ": no frames to write");
  for (const GreyFrame& f : frames)
    if (f.width != frames[0].width || f.height != frames[0].height ||
        f.pixels.size() != static_cast<std::size_t>(f.width) * f.height)
      throw ArgumentError(path + ": frames of different sizes");
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct GifFile {
  GifFileType* gif = nullptr;
  ~GifFile() {
    if (gif) EGifCloseFile(gif, nullptr);
  }
};

struct ColorMap {
  ColorMapObject* map = nullptr;
  ~ColorMap() { GifFreeMapObject(map); }
};

}  // namespace

void write_frame_png(const GreyFrame& f, const std::string& path) {
  // v / 255 quantises back to v exactly in write_png (lround(v / 255 * 255) = v).
  std::vector<float> values(f.pixels.size());
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = f.pixels[i] / 255.0f;
  write_png(values, f.width, f.height, path, 8);
}

void write_gif(const std::vector<GreyFrame>& frames, int fps, const std::string& path) {
  check_frames(frames, path);
  check_writable(path);
  if (frames[0].width > 65535 || frames[0].height > 65535)
    throw ArgumentError(path + ": a GIF is at most 65535 pixels a side");
  StagedOutput out(path);
  {
    int err = 0;
    GifFile g;
    g.gif = EGifOpenFileName(out.path().c_str(), false, &err);
    if (!g.gif) throw FileError(path + ": giflib: " + GifErrorString(err));
    auto fail = [&]() { throw FileError(path + ": giflib: " + GifErrorString(g.gif->Error)); };
    GifColorType grey[256];
    for (int i = 0; i < 256; ++i)
      grey[i] = {static_cast<GifByteType>(i), static_cast<GifByteType>(i),
                 static_cast<GifByteType>(i)};
    ColorMap cmap;
    cmap.map = GifMakeMapObject(256, grey);
    if (!cmap.map) throw MemoryError(path + ": giflib: no colour map");
    EGifSetGifVersion(g.gif, true);
    const int w = frames[0].width, h = frames[0].height;
    if (EGifPutScreenDesc(g.gif, w, h, 8, 0, cmap.map) == GIF_ERROR) fail();
    // The NETSCAPE2.0 application block: loop forever.
    const GifByteType app[] = {'N', 'E', 'T', 'S', 'C', 'A', 'P', 'E', '2', '.', '0'};
    const GifByteType loop[] = {1, 0, 0};
    if (EGifPutExtensionLeader(g.gif, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR ||
        EGifPutExtensionBlock(g.gif, sizeof app, app) == GIF_ERROR ||
        EGifPutExtensionBlock(g.gif, sizeof loop, loop) == GIF_ERROR ||
        EGifPutExtensionTrailer(g.gif) == GIF_ERROR)
      fail();
    GraphicsControlBlock gcb{};
    gcb.DisposalMode = DISPOSAL_UNSPECIFIED;
    gcb.UserInputFlag = false;
    gcb.DelayTime = std::max(1, 100 / std::max(1, fps));  // hundredths of a second
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    const std::size_t ext_len = EGifGCBToExtension(&gcb, ext);
    for (const GreyFrame& f : frames) {
      if (EGifPutExtension(g.gif, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(ext_len), ext) ==
              GIF_ERROR ||
          EGifPutImageDesc(g.gif, 0, 0, w, h, false, nullptr) == GIF_ERROR)
        fail();
      for (int row = 0; row < h; ++row)
        if (EGifPutLine(
                g.gif,
                const_cast<GifPixelType*>(f.pixels.data() + static_cast<std::size_t>(row) * w),
                w) == GIF_ERROR)
          fail();
    }
    GifFileType* gif = g.gif;
    g.gif = nullptr;
    if (EGifCloseFile(gif, &err) == GIF_ERROR)
      throw FileError(path + ": giflib: " + GifErrorString(err));
  }
  out.commit();
}

std::string find_ffmpeg() {
  const char* p = std::getenv("PATH");
  std::stringstream ss(p ? p : "");
  for (std::string dir; std::getline(ss, dir, ':');) {
    if (dir.empty()) continue;
    const std::string c = dir + "/ffmpeg";
    struct stat st {};
    if (stat(c.c_str(), &st) == 0 && S_ISREG(st.st_mode) && access(c.c_str(), X_OK) == 0) return c;
  }
  return "";
}

void write_mp4(const std::vector<GreyFrame>& frames, int fps, const std::string& path) {
  check_frames(frames, path);
  check_writable(path);
  const std::string ffmpeg = find_ffmpeg();
  if (ffmpeg.empty())
    throw ArgumentError(path +
                        ": MP4 export needs the ffmpeg program, and none is on PATH (install "
                        "ffmpeg, or use --gif)");
  StagedOutput out(path);
  std::ostringstream cmd;
  cmd << shell_quote(ffmpeg) << " -hide_banner -loglevel error -nostdin -y -f rawvideo"
      << " -pix_fmt gray -s " << frames[0].width << "x" << frames[0].height << " -r " << fps
      << " -i - -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' -c:v libx264 -pix_fmt yuv420p "
      << shell_quote(out.path()) << " 2>&1";
  // An ffmpeg that stops early must give an error, not a SIGPIPE that ends fvr.
  struct IgnorePipe {
    void (*old)(int) = std::signal(SIGPIPE, SIG_IGN);
    ~IgnorePipe() { std::signal(SIGPIPE, old); }
  } ignore_pipe;
  std::FILE* pipe = popen(cmd.str().c_str(), "w");
  if (!pipe) throw FileError(path + ": cannot start ffmpeg");
  bool ok = true;
  for (const GreyFrame& f : frames)
    ok = ok && std::fwrite(f.pixels.data(), 1, f.pixels.size(), pipe) == f.pixels.size();
  const int status = pclose(pipe);
  if (!ok || status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw FileError(path + ": ffmpeg failed (exit status " +
                    std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
  out.commit();
}

}  // namespace fvr::viewer
