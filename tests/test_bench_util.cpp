// The benchmarks' shared helpers (bench/lib/bench_util.hpp): the one median definition, the
// relative L2 error's edge cases, JSON text, and staged output that leaves nothing behind.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "bench_util.hpp"
#include "fvr/error.hpp"

namespace fs = std::filesystem;
using fvr::bench::Stats;

TEST(BenchStats, MedianOfAnEvenCountIsTheMeanOfTheMiddleTwo) {
  const Stats s = fvr::bench::stats(std::vector<double>{4, 1, 3, 2});
  EXPECT_EQ(s.count, 4u);
  EXPECT_EQ(s.min, 1);
  EXPECT_EQ(s.max, 4);
  EXPECT_EQ(s.median, 2.5);
  EXPECT_EQ(s.mean, 2.5);
  EXPECT_EQ(fvr::bench::stats(std::vector<double>{5, 1, 3}).median, 3);
  EXPECT_EQ(fvr::bench::stats(std::vector<double>{7}).median, 7);
}

TEST(BenchStats, EmptyIsNaNAndSingleIsItsValue) {
  const Stats e = fvr::bench::stats(std::vector<double>{});
  EXPECT_TRUE(e.empty());
  EXPECT_TRUE(std::isnan(e.min) && std::isnan(e.median) && std::isnan(e.mean) && std::isnan(e.max));
  const Stats one = Stats::single(2.5);
  EXPECT_EQ(one.count, 1u);
  EXPECT_EQ(one.min, 2.5);
  EXPECT_EQ(one.max, 2.5);
  // NaN samples sort last: min and median describe the numbers.
  const Stats n = fvr::bench::stats(std::vector<double>{std::nan(""), 1, 2});
  EXPECT_EQ(n.min, 1);
  EXPECT_EQ(n.median, 2);
}

TEST(BenchRelL2, EdgeCasesNeverHideABadImage) {
  const std::vector<float> ref = {3, 4}, same = {3, 4}, off = {3, 5}, zero = {0, 0};
  EXPECT_EQ(fvr::bench::rel_l2(same, ref), 0.0);
  EXPECT_NEAR(fvr::bench::rel_l2(off, ref), 0.2, 1e-12);
  EXPECT_TRUE(std::isnan(fvr::bench::rel_l2(std::vector<float>{1}, ref)));
  EXPECT_EQ(fvr::bench::rel_l2(zero, zero), 0.0);
  EXPECT_TRUE(std::isinf(fvr::bench::rel_l2(ref, zero)));
  const std::vector<float> bad = {std::numeric_limits<float>::quiet_NaN(), 4};
  EXPECT_TRUE(std::isinf(fvr::bench::rel_l2(bad, ref)));
}

TEST(BenchJson, NumbersStringsAndStats) {
  EXPECT_EQ(fvr::bench::json_number(0.1), "0.1");
  EXPECT_EQ(fvr::bench::json_number(std::nan("")), "null");
  EXPECT_EQ(fvr::bench::json_number(std::numeric_limits<double>::infinity()), "null");
  EXPECT_EQ(fvr::bench::json_string("a\"b\\c\n"), "\"a\\\"b\\\\c\\n\"");
  EXPECT_EQ(fvr::bench::json_stat("t", fvr::bench::stats(std::vector<double>{1, 2})),
            "\"t\": {\"min\": 1, \"median\": 1.5, \"mean\": 1.5, \"max\": 2, \"count\": 2}");
}

TEST(BenchStagedFile, WholeOrNothing) {
  const fs::path dir = fs::path(testing::TempDir()) / "fvr_bench_staged";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string target = (dir / "report.json").string();
  { std::ofstream(target) << "old"; }
  try {
    fvr::bench::StagedFile out(target);
    out.stream() << "half";
    throw std::runtime_error("the run failed");
  } catch (const std::runtime_error&) {
  }
  std::ifstream f(target);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(ss.str(), "old");  // the older file as it was
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  fvr::bench::write_file_staged(target, "new\n");
  std::ifstream g(target);
  std::stringstream sg;
  sg << g.rdbuf();
  EXPECT_EQ(sg.str(), "new\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  EXPECT_THROW(fvr::bench::StagedFile((dir / "missing" / "x.json").string()), fvr::FileError);
  fs::remove_all(dir);
}
