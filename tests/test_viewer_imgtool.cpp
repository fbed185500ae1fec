// Small image checks for tests/test_viewer.sh, independent of fvr's own writers:
//   test_viewer_imgtool diff A.png B.png TOL   same size, grey, max |A - B| <= TOL
//   test_viewer_imgtool gif FILE.gif A.png...  one frame per PNG, each equal to it exactly
//   test_viewer_imgtool size FILE.png          prints W H CHANNELS
#include <gif_lib.h>
#include <png.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

struct Grey {
  int w = 0, h = 0, channels = 0;
  std::vector<unsigned char> px;
};

Grey read_png(const std::string& path, bool as_grey) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str())) {
    std::fprintf(stderr, "cannot read %s: %s\n", path.c_str(), img.message);
    std::exit(2);
  }
  Grey g;
  g.w = static_cast<int>(img.width);
  g.h = static_cast<int>(img.height);
  g.channels = PNG_IMAGE_SAMPLE_CHANNELS(img.format);
  img.format = as_grey ? PNG_FORMAT_GRAY : PNG_FORMAT_RGB;
  g.px.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, g.px.data(), 0, nullptr)) {
    std::fprintf(stderr, "cannot decode %s: %s\n", path.c_str(), img.message);
    std::exit(2);
  }
  return g;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string cmd = argc > 1 ? argv[1] : "";
  if (cmd == "diff" && argc == 5) {
    const Grey a = read_png(argv[2], true), b = read_png(argv[3], true);
    const int tol = std::atoi(argv[4]);
    if (a.channels != 1 || b.channels != 1) {
      std::printf("not grey PNGs\n");
      return 1;
    }
    if (a.w != b.w || a.h != b.h) {
      std::printf("sizes differ: %dx%d vs %dx%d\n", a.w, a.h, b.w, b.h);
      return 1;
    }
    int worst = 0;
    long differ = 0, lit = 0;
    for (std::size_t i = 0; i < a.px.size(); ++i) {
      const int d = std::abs(a.px[i] - b.px[i]);
      worst = std::max(worst, d);
      differ += d > 0;
      lit += b.px[i] > 0;
    }
    std::printf("%s vs %s: max diff %d, %ld of %zu pixels differ, %ld non-zero\n", argv[2], argv[3],
                worst, differ, a.px.size(), lit);
    // An all-black reference would make the comparison empty.
    return worst <= tol && lit > 0 ? 0 : 1;
  }
  if (cmd == "gif" && argc >= 4) {
    int err = 0;
    GifFileType* gif = DGifOpenFileName(argv[2], &err);
    if (!gif || DGifSlurp(gif) != GIF_OK) {
      std::printf("cannot read GIF %s\n", argv[2]);
      return 1;
    }
    int status = 0;
    if (gif->ImageCount != argc - 3) {
      std::printf("%d frames, expected %d\n", gif->ImageCount, argc - 3);
      status = 1;
    }
    const ColorMapObject* map = gif->SColorMap;
    for (int f = 0; f < gif->ImageCount && f < argc - 3 && status == 0; ++f) {
      const Grey p = read_png(argv[3 + f], true);
      const SavedImage& s = gif->SavedImages[f];
      if (s.ImageDesc.Width != p.w || s.ImageDesc.Height != p.h) {
        std::printf("frame %d: size differs\n", f);
        status = 1;
        break;
      }
      const ColorMapObject* m = s.ImageDesc.ColorMap ? s.ImageDesc.ColorMap : map;
      for (std::size_t i = 0; i < p.px.size(); ++i) {
        const GifColorType c = m->Colors[s.RasterBits[i]];
        if (c.Red != p.px[i] || c.Green != p.px[i] || c.Blue != p.px[i]) {
          std::printf("frame %d differs from %s at pixel %zu\n", f, argv[3 + f], i);
          status = 1;
          break;
        }
      }
    }
    if (status == 0) std::printf("%s: %d frames equal to the PNGs\n", argv[2], gif->ImageCount);
    DGifCloseFile(gif, &err);
    return status;
  }
  if (cmd == "size" && argc == 3) {
    const Grey g = read_png(argv[2], false);
    std::printf("%d %d %d\n", g.w, g.h, g.channels);
    return 0;
  }
  std::fprintf(stderr, "usage: test_viewer_imgtool diff A B TOL | gif FILE PNG... | size PNG\n");
  return 2;
}
