#pragma once
// Scripted sessions: the --script (headless) and --events (window) files. One command a line,
// '#' starts a comment:
//   view AZ,EL[,ROLL]        set the view (as fvr render --view)
//   euler A,B,G              set the view (as --euler)
//   axis x|y|z|-x|-y|-z      set the view (as --axis)
//   rotation R00 ... R22     set the view: 9 numbers, row-major
//   drag X0,Y0 X1,Y1 [N]     a left-button drag in window pixels (of --window-size), through the
//                            arcball handler, with N intermediate moves (default 8)
//   scroll STEPS             the mouse wheel (display zoom)
//   key K                    a key as the window takes it (see the key list; "esc" for Escape)
//   map MODE                 window:W,L | scale:K | auto[:LO,HI] (as fvr render --map)
//   exp MU | exp off         transmission mapping on with MU, or off
//   invert on|off
//   save NAME.png            the frame (the mapped image at detector size) into --out-dir
//   screenshot NAME.png      the whole window with its panel (window mode only)
//   quit                     end the session (window mode: close the window)
// The whole file is parsed before anything runs, so a bad line fails with nothing written.
#include <optional>
#include <string>
#include <vector>

#include "fvr/image.hpp"
#include "fvr/types.hpp"

namespace fvr::viewer {

struct ScriptCommand {
  enum class Kind { view, drag, scroll, key, map, exp, invert, save, screenshot, quit };
  Kind kind = Kind::view;
  Mat3 rotation{};                        ///< view
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  ///< drag
  int steps = 8;                          ///< drag
  double value = 0;                       ///< scroll steps, exp mu (0: off)
  int key = 0;                            ///< key
  bool flag = false;                      ///< invert
  IntensityMap map;                       ///< map (only mode and its parameters)
  std::string name;                       ///< save, screenshot: a file name in the output folder
  int line = 0;
};

/// Reads and checks a script; throws fvr::Error naming the file and line.
std::vector<ScriptCommand> read_script(const std::string& path);

}  // namespace fvr::viewer
