#include "tools/koop/sweep_grid.hpp"

#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <string>

#include "koop/core/error.hpp"

using namespace koop;
using namespace koop::cli;
namespace fs = std::filesystem;

namespace {

/// `grid` written by grid_toml into a file and read back by apply_grid_file.
SweepGrid round_trip(const SweepGrid& grid) {
  const fs::path file = fs::temp_directory_path() / ("koop-grid-" + std::to_string(::getpid()) + ".toml");
  { std::ofstream(file, std::ios::binary) << grid_toml(grid); }
  SweepGrid back;
  apply_grid_file(back, file.string());
  fs::remove(file);
  return back;
}

void check_same(const SweepGrid& a, const SweepGrid& b) {
  CHECK(a.envs == b.envs);
  CHECK(a.policies == b.policies);
  CHECK(a.seeds == b.seeds);
  CHECK(a.config == b.config);
  CHECK(a.steps == b.steps);
  REQUIRE(a.axes.size() == b.axes.size());
  for (std::size_t i = 0; i < a.axes.size(); ++i) {
    CHECK(a.axes[i].key == b.axes[i].key);
    CHECK(a.axes[i].values == b.axes[i].values);
  }
}

SweepGrid simple() {
  SweepGrid g;
  g.envs = {"Pendulum"};
  g.policies = {"mlp", "koopman"};
  g.seeds = {1, 2};
  return g;
}

}  // namespace

TEST_CASE("sweep.toml reads back exactly the grid it was written from, whatever its strings hold") {
  SweepGrid g;
  g.envs = {"Pendulum", "we\"ird\\\\name", "tab\there", "new\nline", "uni\xc3\xa9\xe2\x82\xac", "]\"\n[set]\nx = 1"};
  g.policies = {"mlp", "\x01\x1f\x7f", "'''", "\"\"\""};
  g.seeds = {0, 7, 9223372036854775807};
  g.config = "dir with \"quotes\"/and\\backslash.toml";
  g.steps = 4096;
  g.axes = {{"ppo.max_grad_norm", {"0.5", "5"}}, {"policy.actor_hidden", {"[64,64]", "[32]"}},
            {"key \"with\" = [brackets]", {"a\"b", "c\\d", "#not a comment"}}};
  // The reader gives the axes in key order; the grid above is already sorted by key except for the quoted one.
  SweepGrid back = round_trip(g);
  std::sort(g.axes.begin(), g.axes.end(), [](const SweepAxis& x, const SweepAxis& y) { return x.key < y.key; });
  check_same(g, back);
  check_same(back, round_trip(back));
}

TEST_CASE("text TOML cannot hold is refused in one line, not written") {
  SweepGrid g = simple();
  g.envs = {"bad\xff"};
  CHECK_THROWS_WITH_AS(grid_toml(g), doctest::Contains("is not UTF-8 text"), Error);
  g.envs = {"overlong\xc0\xaf"};
  CHECK_THROWS_WITH_AS(grid_toml(g), doctest::Contains("is not UTF-8 text"), Error);
  g.envs = {"surrogate\xed\xa0\x80"};
  CHECK_THROWS_WITH_AS(grid_toml(g), doctest::Contains("is not UTF-8 text"), Error);
}

TEST_CASE("run names stay inside the sweep directory whatever the user typed") {
  SweepGrid g = simple();
  g.envs = {"../../etc", "/abs/path", "."};
  g.policies = {"..", "a/b", std::string("nul\0byte", 8)};
  g.axes = {{"x/../../y", {"../..", "/", "a\nb"}}};
  for (const SweepRun& r : expand(g)) {
    CAPTURE(r.name);
    CHECK(r.name.find('/') == std::string::npos);
    CHECK(r.name.find('\0') == std::string::npos);
    CHECK(r.name != "..");
    CHECK(r.name != ".");
    CHECK(r.name.size() <= kMaxRunName);
    CHECK(fs::path(r.name).filename() == fs::path(r.name));
    for (const char c : r.name)
      CHECK((std::isalnum(static_cast<unsigned char>(c)) || std::string("._=+-").find(c) != std::string::npos));
  }
}

TEST_CASE("a long setting keeps a readable start and a hash, so two long settings never share a directory") {
  SweepGrid g = simple();
  g.axes = {{"env.options.terrain", {std::string(300, 'a') + "1", std::string(300, 'a') + "2"}}};
  const std::vector<SweepRun> runs = expand(g);
  CHECK(runs.front().name.rfind("Pendulum-mlp-env.options.terrain=aaa", 0) == 0);
  for (const SweepRun& r : runs) CHECK(r.name.size() <= kMaxRunName);
  CHECK(runs[0].setting != runs[2].setting);  // seeds 1, 2 of the first value, then the second value
  CHECK(runs[0].setting == runs[1].setting);
}

TEST_CASE("two settings that a file name cannot tell apart are refused, not merged") {
  SweepGrid g = simple();
  g.axes = {{"policy.actor_hidden", {"[64,64]", "(64,64)"}}};
  CHECK_THROWS_WITH_AS(expand(g), doctest::Contains("would share the run directory"), Error);
}

TEST_CASE("a repeated env, policy, seed, key or value is refused: it is no independent sample") {
  SweepGrid g = simple();
  CHECK_NOTHROW(check_grid(g));
  g.seeds = {1, 2, 1};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("seed 1 is given twice"), Error);
  g = simple();
  g.policies = {"mlp", "mlp"};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("policy 'mlp' is given twice"), Error);
  g = simple();
  g.envs = {"Pendulum", "Pendulum"};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("env 'Pendulum' is given twice"), Error);
  g = simple();
  g.axes = {{"ppo.gamma", {"0.9"}}, {"ppo.gamma", {"0.99"}}};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("--set ppo.gamma is given twice"), Error);
  g = simple();
  g.axes = {{"ppo.gamma", {"0.9", "0.99", "0.9"}}};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("'0.9' is given twice"), Error);
}

TEST_CASE("control characters and non-UTF-8 text in a grid are refused with a short, printable message") {
  SweepGrid g = simple();
  g.axes = {{"ppo.gamma", {"0.9\n"}}};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("'0.9\\x0a' holds a control character"), Error);
  g = simple();
  g.envs = {std::string(1 << 20, 'x') + "\x01"};
  try {
    check_grid(g);
    FAIL("a megabyte env name was accepted");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).size() < 200);
  }
  g = simple();
  g.policies = {"\xff"};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("is not UTF-8 text"), Error);
  g = simple();
  g.policies = {""};
  CHECK_THROWS_WITH_AS(check_grid(g), doctest::Contains("policy is empty"), Error);
}

TEST_CASE("a grid file that is a FIFO or a device is refused, not waited on") {
  SweepGrid g;
  CHECK_THROWS_WITH_AS(apply_grid_file(g, "/dev/zero"), doctest::Contains("is not a regular file"), Error);
  const fs::path fifo = fs::temp_directory_path() / ("koop-grid-fifo-" + std::to_string(::getpid()));
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK_THROWS_WITH_AS(apply_grid_file(g, fifo.string()), doctest::Contains("is not a regular file"), Error);
  fs::remove(fifo);
}
