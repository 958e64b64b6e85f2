#include <doctest/doctest.h>
#include <sys/resource.h>

#include <csignal>

#include <filesystem>
#include <fstream>

#include "approx.hpp"
#include "koop/nn/params.hpp"

using namespace koop;
using namespace koop::nn;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  TempDir() : path(fs::temp_directory_path() / fs::path("koop-archive-" + std::to_string(::getpid()))) {
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string file(const std::string& name) const { return (path / name).string(); }
  fs::path path;
};

std::string read(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void write(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

Archive sample() {
  Rng rng(1);
  Archive a;
  a.put("w", rng.normal_matrix<float>(3, 4));
  a.put("d", rng.normal_matrix<double>(2, 2));
  a.put("empty", Matrix<double>(0, 3));
  a.put_int("step", -42);
  a.put_text("env", "BipedalWalker");
  return a;
}

}  // namespace

TEST_CASE("an archive round-trips exactly through a file") {
  TempDir dir;
  Archive a = sample();
  a.save(dir.file("a.koop"));
  Archive b = Archive::load(dir.file("a.koop"));
  CHECK(b.names() == a.names());
  CHECK(b.get<float>("w") == a.get<float>("w"));
  CHECK(b.get<double>("d") == a.get<double>("d"));
  CHECK(b.get<double>("empty").cols() == 3);
  CHECK(b.get_int("step") == -42);
  CHECK(b.get_text("env") == "BipedalWalker");
  for (const auto& e : fs::directory_iterator(dir.path)) CHECK(e.path().filename() == "a.koop");
}

TEST_CASE("every corrupt file fails with a clear error") {
  TempDir dir;
  const std::string good = sample().to_bytes();
  CHECK_THROWS_WITH_AS(Archive::load(dir.file("missing.koop")), doctest::Contains("cannot read"), Error);

  write(dir.file("text.koop"), "hello, this is not an archive at all");
  CHECK_THROWS_WITH_AS(Archive::load(dir.file("text.koop")), doctest::Contains("not a koop archive"), Error);

  std::string other_version = good;
  other_version[8] = 9;
  write(dir.file("v9.koop"), other_version);
  CHECK_THROWS_WITH_AS(Archive::load(dir.file("v9.koop")), doctest::Contains("version 9"), Error);

  for (std::size_t at : {std::size_t{20}, good.size() / 2, good.size() - 9}) {
    CAPTURE(at);
    std::string flipped = good;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
    CHECK_THROWS_WITH_AS(Archive::from_bytes(flipped, "f"), doctest::Contains("checksum"), Error);
  }
  for (std::size_t keep : {std::size_t{0}, std::size_t{5}, std::size_t{12}, good.size() / 3, good.size() - 1}) {
    CAPTURE(keep);
    CHECK_THROWS_AS(Archive::from_bytes(good.substr(0, keep), "t"), Error);
  }
}

TEST_CASE("loading parameters checks everything first and leaves the model unchanged on a mismatch") {
  Rng rng(2);
  Param<double> w("w", rng.normal_matrix<double>(2, 3)), b("b", rng.normal_matrix<double>(1, 3));
  Archive a;
  save_params<double>(a, {&w, &b});

  Param<double> w2("w", Matrix<double>::Zero(2, 3)), b2("b", Matrix<double>::Zero(1, 4));  // b has another shape
  CHECK_THROWS_WITH_AS(load_params<double>(a, {&w2, &b2}), doctest::Contains("'b' is 1x3 in the file but 1x4"), Error);
  CHECK(w2.value.isZero());
  CHECK(w2.version == 0);

  Param<double> extra("extra", Matrix<double>::Zero(1, 1));
  CHECK_THROWS_WITH_AS(load_params<double>(a, {&w2, &extra}), doctest::Contains("'extra' is missing"), Error);
  CHECK(w2.value.isZero());

  Param<float> wf("w", Matrix<float>::Zero(2, 3));
  CHECK_THROWS_WITH_AS(load_params<float>(a, {&wf}),
                       "parameter 'w' is double in the file but float in the model (load it with "
                       "ScalarConversion::Convert to convert)",
                       Error);

  Param<double> w3("w", Matrix<double>::Zero(2, 3)), b3("b", Matrix<double>::Zero(1, 3));
  load_params<double>(a, {&w3, &b3});
  CHECK(w3.value == w.value);
  CHECK(b3.value == b.value);
  CHECK(w3.version == 1);
}

TEST_CASE("a file too large to be an archive is refused from its size, one that is no archive from its first bytes") {
  TempDir dir;
  // Sparse files of 5 GiB: nothing of them is read but the first bytes.
  const std::string junk = dir.file("huge.bin"), big = dir.file("huge.koop");
  write(junk, "not an archive");
  fs::resize_file(junk, std::uintmax_t{5} << 30);
  CHECK_THROWS_WITH_AS(Archive::load(junk), doctest::Contains("not a koop archive"), Error);
  write(big, sample().to_bytes());
  fs::resize_file(big, std::uintmax_t{5} << 30);
  CHECK_THROWS_WITH_AS(Archive::load(big), doctest::Contains("larger than the 4 GiB koop reads"), Error);
  fs::remove(junk);
  fs::remove(big);
}

TEST_CASE("a failed save leaves the previous file intact and no temporary behind") {
  TempDir dir;
  const std::string path = dir.file("ckpt.koop");
  sample().save(path);
  const std::string before = read(path);
  // The temporary file cannot be written past a few bytes (as on a full disk): the save fails part way.
  rlimit saved{};
  ::getrlimit(RLIMIT_FSIZE, &saved);
  rlimit small = saved;
  small.rlim_cur = 16;
  const auto handler = std::signal(SIGXFSZ, SIG_IGN);
  ::setrlimit(RLIMIT_FSIZE, &small);
  CHECK_THROWS_WITH_AS(sample().save(path), doctest::Contains("cannot write"), Error);
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, handler);
  CHECK(read(path) == before);
  for (const auto& e : fs::directory_iterator(dir.path))
    CHECK(e.path().filename().string().find(".tmp.") == std::string::npos);
  CHECK_THROWS_AS(sample().save(dir.file("no/such/dir/x.koop")), Error);
}

TEST_CASE("a float checkpoint loads into a double model and back when conversion is asked for") {
  Rng rng(5);
  Param<float> wf("w", rng.normal_matrix<float>(3, 2));
  Archive floats;
  save_params<float>(floats, {&wf});
  Param<double> wd("w", Matrix<double>::Zero(3, 2));
  load_params<double>(floats, {&wd}, "param/", ScalarConversion::Convert);
  CHECK(wd.value == wf.value.cast<double>());  // exact: every float is a double

  Archive doubles;
  wd.value(0, 0) = 0.1;  // not a float: rounds to the nearest one
  save_params<double>(doubles, {&wd});
  Param<float> back("w", Matrix<float>::Zero(3, 2));
  load_params<float>(doubles, {&back}, "param/", ScalarConversion::Convert);
  CHECK(back.value(0, 0) == 0.1f);
  CHECK(back.value(1, 1) == wf.value(1, 1));

  wd.value(2, 1) = 1e300;  // beyond float: refused, the model unchanged
  save_params<double>(doubles, {&wd});
  CHECK_THROWS_WITH_AS(load_params<float>(doubles, {&back}, "param/", ScalarConversion::Convert),
                       "archive entry 'param/w' holds a value beyond float's range", Error);
  CHECK(back.value(0, 0) == 0.1f);
}
