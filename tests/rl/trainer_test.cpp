// The trainer: files in the run directory, refusing to overwrite a run, and resume equal to an uninterrupted run.

#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "rl/run.hpp"
#include "rl/trainer.hpp"

using namespace koop;
using namespace koop::rl;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  explicit TempDir(const std::string& tag)
      : path(fs::temp_directory_path() / fs::path("koop-trainer-" + tag + "-" + std::to_string(::getpid()))) {
    fs::remove_all(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string str() const { return path.string(); }
  fs::path path;
};

TrainConfig small(PolicyKind kind) {
  TrainConfig c;
  apply_toml(c, builtin_config("Pendulum"), "Pendulum");
  c.policy.kind = kind;
  c.ppo.num_steps = 128;
  c.ppo.total_steps = 8 * 4 * 128;
  c.ppo.num_minibatches = 8;
  c.ppo.update_epochs = 2;
  c.checkpoint_every = 2;
  c.eval_episodes = 2;
  return c;
}

/// metrics.csv without the wall-clock columns, which differ between any two runs.
std::vector<std::string> metrics_without_times(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  std::vector<std::string> rows;
  std::vector<std::string> header;
  std::getline(in, line);
  std::stringstream hs(line);
  for (std::string h; std::getline(hs, h, ',');) header.push_back(h);
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::string row, cell;
    for (std::size_t i = 0; std::getline(ls, cell, ','); ++i)
      if (header[i].find("second") == std::string::npos) row += cell + ",";
    rows.push_back(row);
  }
  return rows;
}

}  // namespace

TEST_CASE("a run writes its config, metrics, checkpoints and summary") {
  TempDir dir("files");
  TrainerOptions o;
  o.out_dir = dir.str();
  int calls = 0;
  TrainSummary s = train(small(PolicyKind::Koopman), o, [&](const IterationStats&, const TrainProgress& p) {
    ++calls;
    CHECK(p.num_iterations == 8);
  });
  CHECK(calls == 8);
  CHECK(s.iterations == 8);
  CHECK(s.eval.returns.size() == 2);
  for (const char* f : {"config.toml", "metrics.csv", "summary.json", "checkpoints/latest.koop", "checkpoints/best.koop"})
    CHECK(fs::exists(dir.path / f));
  CHECK(metrics_without_times(dir.path / "metrics.csv").size() == 8);
  LoadedPolicy p = load_policy((dir.path / "checkpoints/latest.koop").string());
  CHECK(p.config.env == "Pendulum");
  CHECK(p.spec.obs_dim == 3);
}

TEST_CASE("an existing run is not overwritten without --force, and a resume needs a checkpoint") {
  TempDir dir("refuse");
  TrainerOptions o;
  o.out_dir = dir.str();
  train(small(PolicyKind::Mlp), o, nullptr);
  const auto before = fs::last_write_time(dir.path / "metrics.csv");
  CHECK_THROWS_WITH_AS(train(small(PolicyKind::Mlp), o, nullptr), doctest::Contains("holds another run"), Error);
  CHECK(fs::last_write_time(dir.path / "metrics.csv") == before);
  TempDir empty("empty");
  TrainerOptions r;
  r.out_dir = empty.str();
  r.resume = true;
  CHECK_THROWS_WITH_AS(train(small(PolicyKind::Mlp), r, nullptr), doctest::Contains("no checkpoint"), Error);
  o.force = true;
  CHECK_NOTHROW(train(small(PolicyKind::Mlp), o, nullptr));
}

TEST_CASE("stop then resume gives the same metrics as an uninterrupted run") {
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::KoopmanResidual}) {
    CAPTURE(policy_kind_name(kind));
    const TrainConfig c = small(kind);
    TempDir straight("straight"), split("split");
    TrainerOptions a;
    a.out_dir = straight.str();
    train(c, a, nullptr);

    std::atomic<bool> stop{false};
    TrainerOptions b;
    b.out_dir = split.str();
    b.stop = &stop;
    TrainSummary first = train(c, b, [&](const IterationStats& s, const TrainProgress&) {
      if (s.iteration == 3) stop = true;  // like Ctrl-C during iteration 3
    });
    CHECK(first.interrupted);
    CHECK(first.iterations == 3);
    TrainerOptions r;
    r.out_dir = split.str();
    r.resume = true;
    TrainSummary second = train(load_run_config(split.str()), r, nullptr);
    CHECK_FALSE(second.interrupted);
    const std::vector<std::string> expected = metrics_without_times(straight.path / "metrics.csv");
    const std::vector<std::string> got = metrics_without_times(split.path / "metrics.csv");
    REQUIRE(expected.size() == got.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      INFO("row " << i + 1 << "\n uninterrupted " << expected[i] << "\n resumed       " << got[i]);
      CHECK(expected[i] == got[i]);
    }
    CHECK(second.eval.mean_return == doctest::Approx(train(c, [&] {
                                                         TrainerOptions f = a;
                                                         f.force = true;
                                                         return f;
                                                       }(), nullptr).eval.mean_return));
  }
}

TEST_CASE("a checkpoint of another env or policy is refused") {
  TempDir dir("other");
  TrainerOptions o;
  o.out_dir = dir.str();
  train(small(PolicyKind::Mlp), o, nullptr);
  const std::string ckpt = (dir.path / "checkpoints/latest.koop").string();
  TrainConfig koopman = small(PolicyKind::Koopman);
  std::unique_ptr<Run> run = make_run(koopman);
  CHECK_THROWS_WITH_AS(load_checkpoint(ckpt, *run), doctest::Contains("holds a mlp policy"), Error);
  TrainConfig bigger = small(PolicyKind::Mlp);
  bigger.policy.actor_hidden = {32};
  std::unique_ptr<Run> run2 = make_run(bigger);
  CHECK_THROWS_WITH_AS(load_checkpoint(ckpt, *run2), doctest::Contains("in the file"), Error);
  std::ofstream(dir.path / "junk.koop") << "junk";
  CHECK_THROWS_WITH_AS(load_policy((dir.path / "junk.koop").string()), doctest::Contains("not a koop archive"), Error);
}
