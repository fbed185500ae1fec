#include "viewer/script.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "viewer/core.hpp"

namespace fvr::viewer {

namespace {

std::vector<double> numbers(const std::string& text, std::size_t lo, std::size_t hi,
                            const std::string& what) {
  std::vector<double> out;
  std::string cur;
  std::stringstream ss(text);
  while (std::getline(ss, cur, ',')) {
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(cur, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    while (used < cur.size() && (cur[used] == ' ' || cur[used] == '\t')) ++used;
    if (cur.empty() || used != cur.size() || !std::isfinite(v))
      throw Error(what + ": '" + text + "' is not a list of finite numbers");
    out.push_back(v);
  }
  if (out.size() < lo || out.size() > hi)
    throw Error(what + ": expected " + std::to_string(lo) +
                (hi > lo ? " to " + std::to_string(hi) : std::string()) + " numbers, got '" + text +
                "'");
  return out;
}

bool is_plain_png_name(const std::string& n) {
  if (n.size() < 5 || n.substr(n.size() - 4) != ".png") return false;
  return n.find('/') == std::string::npos && n != ".png" && n[0] != '.';
}

}  // namespace

std::vector<ScriptCommand> read_script(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw FileError("script '" + path + "': cannot be read");
  std::vector<ScriptCommand> out;
  std::string line;
  int number = 0;
  while (std::getline(f, line)) {
    ++number;
    if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word)) continue;
    std::vector<std::string> args;
    for (std::string a; ls >> a;) args.push_back(a);
    ScriptCommand c;
    c.line = number;
    const std::string where = "script '" + path + "' line " + std::to_string(number);
    auto need = [&](std::size_t lo, std::size_t hi) {
      if (args.size() < lo || args.size() > hi)
        throw Error(where + ": '" + word + "' takes " + std::to_string(lo) +
                    (hi > lo ? " to " + std::to_string(hi) : std::string()) + " argument(s)");
    };
    try {
      if (word == "view") {
        need(1, 1);
        std::vector<double> v = numbers(args[0], 2, 3, "view");
        c.rotation = rotation_from_azimuth_elevation(v[0], v[1], v.size() > 2 ? v[2] : 0.0);
      } else if (word == "euler") {
        need(1, 1);
        std::vector<double> v = numbers(args[0], 3, 3, "euler");
        c.rotation = rotation_from_euler_zyz(v[0], v[1], v[2]);
      } else if (word == "axis") {
        need(1, 1);
        c.rotation = rotation_for_axis(args[0]);
      } else if (word == "rotation") {
        need(9, 9);
        std::string joined;
        for (const std::string& a : args) joined += (joined.empty() ? "" : ",") + a;
        std::vector<double> v = numbers(joined, 9, 9, "rotation");
        for (int i = 0; i < 9; ++i) c.rotation[static_cast<std::size_t>(i)] = v[i];
        validate_rotation(c.rotation);
      } else if (word == "drag") {
        need(2, 3);
        c.kind = ScriptCommand::Kind::drag;
        std::vector<double> a = numbers(args[0], 2, 2, "drag X0,Y0");
        std::vector<double> b = numbers(args[1], 2, 2, "drag X1,Y1");
        c.x0 = a[0], c.y0 = a[1], c.x1 = b[0], c.y1 = b[1];
        if (args.size() > 2) {
          double n = numbers(args[2], 1, 1, "drag steps")[0];
          if (!(n >= 0 && n <= 1000 && n == std::floor(n)))
            throw Error("drag: steps must be a whole number 0 to 1000");
          c.steps = static_cast<int>(n);
        }
      } else if (word == "scroll") {
        need(1, 1);
        c.kind = ScriptCommand::Kind::scroll;
        c.value = numbers(args[0], 1, 1, "scroll")[0];
      } else if (word == "key") {
        need(1, 1);
        c.kind = ScriptCommand::Kind::key;
        if (args[0] == "esc" || args[0] == "Esc") {
          c.key = kKeyEscape;
        } else if (args[0].size() == 1) {
          c.key = static_cast<unsigned char>(args[0][0]);
        } else {
          throw Error("key: one character or 'esc', got '" + args[0] + "'");
        }
        bool known = c.key == kKeyEscape;
        for (char k : std::string("rfFpPcbeima][=-sShq")) known = known || c.key == k;
        if (!known) throw Error("key: '" + args[0] + "' is not one of the viewer's keys");
      } else if (word == "map") {
        need(1, 1);
        c.kind = ScriptCommand::Kind::map;
        c.map = parse_intensity_map(args[0]);
      } else if (word == "exp") {
        need(1, 1);
        c.kind = ScriptCommand::Kind::exp;
        if (args[0] != "off") {
          c.value = numbers(args[0], 1, 1, "exp")[0];
          if (!(c.value > 0)) throw Error("exp: MU must be positive");
        }
      } else if (word == "invert") {
        need(1, 1);
        c.kind = ScriptCommand::Kind::invert;
        if (args[0] != "on" && args[0] != "off") throw Error("invert: on or off");
        c.flag = args[0] == "on";
      } else if (word == "save" || word == "screenshot") {
        need(1, 1);
        c.kind = word == "save" ? ScriptCommand::Kind::save : ScriptCommand::Kind::screenshot;
        if (!is_plain_png_name(args[0]))
          throw Error(word + ": '" + args[0] + "' must be a file name ending in .png, no folder");
        c.name = args[0];
      } else if (word == "quit") {
        need(0, 0);
        c.kind = ScriptCommand::Kind::quit;
      } else {
        throw Error("unknown command '" + word + "'");
      }
    } catch (const Error& e) {  // every mistake on a line is the script file's content
      const std::string m = e.what();
      throw FormatError(m.rfind("script '", 0) == 0 ? m : where + ": " + m);
    }
    out.push_back(std::move(c));
  }
  if (f.bad()) throw FileError("script '" + path + "': read error");
  return out;
}

}  // namespace fvr::viewer
