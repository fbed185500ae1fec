// Messages of other libraries made fit for fvr's one-line errors.
#include "common/message.hpp"

#include <cctype>
#include <regex>

namespace fvr {

std::string one_line_message(const std::string& s) {
  std::string out;
  bool space = false;
  for (char c : s) {
    if (std::isspace(static_cast<unsigned char>(c))) {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += c;
  }
  return out;
}

std::string clean_library_message(const std::string& s) {
  static const std::regex patterns[] = {
      std::regex(
          R"((itk::ERROR|ITK ERROR|itk::ExceptionObject)[: ]*(\w+)?(\(0x[0-9a-fA-F]+\))?:? *)"),
      std::regex(R"((Location|File|Line|Description): *("[^"]*"|\S+)? *)"),
      std::regex(R"((/[\w.+-]+)+\.(cxx|cpp|cc|hxx|txx|hpp|h|c)(:\d+)?:? *)"),
      std::regex(R"(\(?0x[0-9a-fA-F]{4,}\)?)"),
  };
  std::string out = one_line_message(s);
  // A failed assert() prints "prog: file:line: signature: Assertion `expr' failed.": keep expr.
  static const std::regex assertion(R"(.*Assertion [`'](.*)' failed\.?.*)");
  if (std::smatch m; std::regex_match(out, m, assertion))
    out = "internal assertion '" + m[1].str() + "' failed";
  // NrrdIO chains every caller's complaint ("[nrrd] nrrdLoad: trouble ... [nrrd] _nrrdX: the
  // reason"): the reason is the last link.
  if (const auto at = out.rfind("[nrrd] "); at != std::string::npos) {
    std::string last = out.substr(at + 7);
    static const std::regex function(R"(^_?\w+: *)");
    out = std::regex_replace(last, function, "");
  }
  for (const std::regex& re : patterns) out = std::regex_replace(out, re, "");
  out = one_line_message(out);
  while (!out.empty() && (out.back() == ':' || out.back() == ' ')) out.pop_back();
  if (out.size() > 300) out = out.substr(0, 297) + "...";
  return out;
}

}  // namespace fvr
