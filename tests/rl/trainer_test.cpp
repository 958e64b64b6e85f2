// The trainer: files in the run directory, refusing to overwrite a run, and resume equal to an uninterrupted run.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <fstream>
#include <sstream>
#include <utility>

#include "koop/envs/registry.hpp"
#include "koop/rl/evaluate.hpp"
#include "koop/rl/run.hpp"
#include "koop/nn/archive.hpp"
#include "koop/rl/run_dir.hpp"
#include "koop/rl/trainer.hpp"
#include "run_files.hpp"

using namespace koop;
using namespace koop::rl;
namespace fs = std::filesystem;
using test::TempDir;
using test::metrics_without_times;

namespace {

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

}  // namespace

TEST_CASE("a run writes its config, metrics, checkpoints and summary") {
  TempDir dir("trainer-files");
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
  // summary.json reads back as what train() returned (koop sweep and --resume rely on it).
  const std::optional<TrainSummary> read = read_summary(dir.str());
  REQUIRE(read);
  CHECK(read->iterations == s.iterations);
  CHECK(read->env_steps == s.env_steps);
  CHECK(!read->interrupted);
  CHECK(!read->diverged);
  CHECK(read->guard_events == s.guard_events);
  CHECK(read->skipped_updates == s.skipped_updates);
  CHECK(read->eval.mean_return == doctest::Approx(s.eval.mean_return).epsilon(1e-5));
  CHECK(!read_summary((dir.path / "checkpoints").string()));
}

TEST_CASE("an existing run is not overwritten without --force, and a resume needs a checkpoint") {
  TempDir dir("trainer-refuse");
  TrainerOptions o;
  o.out_dir = dir.str();
  train(small(PolicyKind::Mlp), o, nullptr);
  const auto before = fs::last_write_time(dir.path / "metrics.csv");
  CHECK_THROWS_WITH_AS(train(small(PolicyKind::Mlp), o, nullptr), doctest::Contains("holds another run"), Error);
  TrainerOptions r;
  r.out_dir = dir.str();  // a finished run is not resumed again without more steps
  r.resume = true;
  CHECK_THROWS_WITH_AS(train(small(PolicyKind::Mlp), r, nullptr), doctest::Contains("already did all its"), Error);
  CHECK(fs::last_write_time(dir.path / "metrics.csv") == before);
  TempDir empty("empty");
  fs::create_directories(empty.path);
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
    TempDir straight("trainer-straight"), split("trainer-split");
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

TEST_CASE("a stop before or during the final evaluation leaves it to the resume, which writes it") {
  const TrainConfig c = small(PolicyKind::Mlp);
  TempDir straight("trainer-eval-straight"), split("trainer-eval-split");
  TrainerOptions a;
  a.out_dir = straight.str();
  const TrainSummary whole = train(c, a, nullptr);

  std::atomic<bool> stop{false};
  TrainerOptions b;
  b.out_dir = split.str();
  b.stop = &stop;
  const TrainSummary first = train(c, b, [&](const IterationStats&, const TrainProgress& p) {
    if (p.iteration == p.num_iterations) stop = true;  // like Ctrl-C during the last iteration
  });
  CHECK(first.interrupted);
  CHECK(first.iterations == whole.iterations);
  CHECK(first.eval.returns.empty());
  REQUIRE(read_summary(split.str()));
  CHECK(read_summary(split.str())->interrupted);
  TrainerOptions r;
  r.out_dir = split.str();
  r.resume = true;
  const TrainSummary second = train(load_run_config(split.str()), r, nullptr);
  CHECK_FALSE(second.interrupted);
  CHECK(second.eval.returns.size() == static_cast<std::size_t>(c.eval_episodes));
  CHECK(second.eval.mean_return == doctest::Approx(whole.eval.mean_return));
  CHECK(second.final_return == doctest::Approx(whole.final_return));
  CHECK(std::isfinite(second.final_return));

  // A stop that comes while the evaluation runs ends it within a step, with no half-counted episodes.
  std::unique_ptr<Run> run = make_run(c);
  std::unique_ptr<envs::Env> env = envs::make_env(c.env, c.env_options);
  const std::atomic<bool> now{true};
  const EvalResult stopped = evaluate(*env, *run->policy, run->learner->obs_normalizer(), 1000, true, 1, &now);
  CHECK(stopped.stopped);
  CHECK(stopped.returns.empty());
}

TEST_CASE("a checkpoint of another env or policy is refused") {
  TempDir dir("trainer-other");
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
  CHECK_THROWS_WITH_AS(load_checkpoint(ckpt, *run2), doctest::Contains("another policy.actor_hidden"), Error);
  nn::Archive nan_param = nn::Archive::load(ckpt);
  const std::string first = "param/" + run2->policy->params().front()->name;
  Matrix<float> w = nan_param.get<float>(first);
  w(0, 0) = NAN;
  nan_param.put<float>(first, w);
  const std::string crafted = (dir.path / "crafted.koop").string();
  nan_param.save(crafted);
  const std::string expected = crafted + ": entry '" + first + "' holds a non-finite number";
  CHECK_THROWS_WITH_AS(load_policy(crafted), doctest::Contains(expected.c_str()), Error);
  std::ofstream(dir.path / "junk.koop") << "junk";
  CHECK_THROWS_WITH_AS(load_policy((dir.path / "junk.koop").string()), doctest::Contains("not a koop archive"), Error);
}

namespace {

std::string read_file(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void touch_file(const fs::path& p, const std::string& text = "x") {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

}  // namespace

TEST_CASE("a run owns its directory: a live run is never joined or replaced") {
  TempDir dir("trainer-lock");
  fs::create_directories(dir.path);
  RunDirLock held(dir.str());  // as a live run in another process holds it (flock locks exclude per open file)
  for (bool resume : {false, true})
    for (bool force : {false, true}) {
      CAPTURE(resume);
      CAPTURE(force);
      TrainerOptions o;
      o.out_dir = dir.str();
      o.resume = resume;
      o.force = force;
      CHECK_THROWS_WITH_AS(train(small(PolicyKind::Mlp), o, nullptr), doctest::Contains("another koop run (pid "),
                           Error);
    }
  CHECK_FALSE(fs::exists(dir.path / "config.toml"));
}

TEST_CASE("every koop result counts as a run; files that hold no result do not; foreign and unsafe targets are refused") {
  TrainConfig c = small(PolicyKind::Mlp);
  c.ppo.total_steps = 2 * 128;
  c.eval_episodes = 0;
  // The files of a real run, copied one at a time into an empty directory.
  TempDir source("trainer-source");
  TrainerOptions so;
  so.out_dir = source.str();
  train(c, so, nullptr);
  fs::copy_file(source.path / "checkpoints/latest.koop", source.path / "checkpoints/best.koop");
  for (const char* result : {"metrics.csv", "summary.json", "checkpoints/latest.koop", "checkpoints/best.koop"}) {
    CAPTURE(result);
    TempDir dir("trainer-artefact");
    fs::create_directories((dir.path / result).parent_path());
    fs::copy_file(source.path / result, dir.path / result);
    const std::string before = read_file(dir.path / result);
    TrainerOptions o;
    o.out_dir = dir.str();
    CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains("holds another run"), Error);
    CHECK(read_file(dir.path / result) == before);
    o.force = true;
    CHECK_NOTHROW(train(c, o, nullptr));
  }
  // A run killed before it produced anything (config, header, lock, a temporary file) restarts without --force,
  // and the temporary files of killed writes are removed.
  const std::string metrics = read_file(source.path / "metrics.csv");
  const std::string header = metrics.substr(0, metrics.find('\n') + 1);
  const std::pair<const char*, std::string> leftovers[] = {
      {"config.toml", read_file(source.path / "config.toml")}, {"metrics.csv", header}, {".koop-lock", "4242"},
      {"config.toml.tmp.123", "half"}, {"config.toml.tmp.Ab3xY9", ""}, {"checkpoints", ""},
      {"checkpoints/latest.koop.tmp.99", "KOOP"}};
  for (const auto& [leftover, text] : leftovers) {
    CAPTURE(leftover);
    TempDir dir("trainer-leftover");
    if (std::string(leftover) == "checkpoints")
      fs::create_directories(dir.path / leftover);
    else
      touch_file(dir.path / leftover, text);
    TrainerOptions o;
    o.out_dir = dir.str();
    CHECK_NOTHROW(train(c, o, nullptr));
    for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir.path))
      CHECK(e.path().filename().string().find(".tmp.") == std::string::npos);
  }
  // A file with one of koop's names that koop did not write is never replaced without --force, nor resumed.
  for (const char* name : {"config.toml", "metrics.csv", "summary.json", "checkpoints/latest.koop",
                           "checkpoints/best.koop"}) {
    CAPTURE(name);
    TempDir dir("trainer-users-file");
    touch_file(dir.path / name, "step,reward\n1,2\n");
    TrainerOptions o;
    o.out_dir = dir.str();
    const std::string expected = std::string(name) + " was not written by koop; move it away, or use --force";
    CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains(expected.c_str()), Error);
    CHECK(read_file(dir.path / name) == "step,reward\n1,2\n");
    if (std::string(name) != "checkpoints/latest.koop") {
      fs::create_directories(dir.path / "checkpoints");
      fs::copy_file(source.path / "checkpoints/latest.koop", dir.path / "checkpoints/latest.koop");
      o.resume = true;
      CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains("was not written by koop, so this is no koop run"),
                           Error);
      CHECK(read_file(dir.path / name) == "step,reward\n1,2\n");
      o.resume = false;
    }
    o.force = true;
    CHECK_NOTHROW(train(c, o, nullptr));
    CHECK(read_file(dir.path / name) != "step,reward\n1,2\n");
  }
  TempDir foreign("foreign");
  touch_file(foreign.path / "notes.txt");
  TrainerOptions o;
  o.out_dir = foreign.str();
  CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains("not a koop run"), Error);
  o.force = true;
  CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains("not a koop run"), Error);
  CHECK(fs::directory_iterator(foreign.path) != fs::directory_iterator());
  CHECK_FALSE(fs::exists(foreign.path / "config.toml"));
  o.out_dir = "/";
  CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains("filesystem root"), Error);
  o.out_dir = (foreign.path / "notes.txt").string();
  CHECK_THROWS_WITH_AS(train(c, o, nullptr), doctest::Contains("not a directory"), Error);
  for (const char* wrong : {"metrics.csv", "config.toml", "checkpoints/latest.koop"}) {
    CAPTURE(wrong);
    TempDir dir("trainer-nonregular");
    fs::create_directories(dir.path / wrong);  // a directory where koop keeps a file
    TrainerOptions f;
    f.out_dir = dir.str();
    f.force = true;
    CHECK_THROWS_WITH_AS(train(c, f, nullptr), doctest::Contains("is not a regular file"), Error);
  }
}

TEST_CASE("a run killed before its first periodic checkpoint resumes to the same result") {
  TrainConfig c = small(PolicyKind::Mlp);
  c.checkpoint_every = 1000;
  TempDir straight("trainer-kill-straight"), killed("kill");
  TrainerOptions a;
  a.out_dir = straight.str();
  train(c, a, nullptr);
  TrainerOptions b;
  b.out_dir = killed.str();
  struct Killed {};
  CHECK_THROWS_AS(train(c, b, [](const IterationStats& s, const TrainProgress&) {
                    if (s.iteration == 3) throw Killed{};  // the process dies: nothing after this runs
                  }),
                  Killed);
  CHECK(fs::exists(killed.path / "checkpoints/latest.koop"));
  TrainerOptions again = b;
  CHECK_THROWS_WITH_AS(train(c, again, nullptr), doctest::Contains("--resume"), Error);
  TrainerOptions r = b;
  r.resume = true;
  train(c, r, nullptr);
  CHECK(metrics_without_times(killed.path / "metrics.csv") == metrics_without_times(straight.path / "metrics.csv"));
}

TEST_CASE("a resume with a new total extends the run and records the new total") {
  TrainConfig c = small(PolicyKind::Mlp);
  c.eval_episodes = 0;
  TempDir dir("trainer-extend");
  TrainerOptions o;
  o.out_dir = dir.str();
  train(c, o, nullptr);
  TrainConfig longer = load_run_config(dir.str());
  longer.ppo.total_steps = 12 * 4 * 128;  // 12 iterations instead of 8
  TrainerOptions r = o;
  r.resume = true;
  TrainSummary s = train(longer, r, nullptr);
  CHECK(s.iterations == 12);
  CHECK(load_run_config(dir.str()).ppo.total_steps == 12 * 4 * 128);
  CHECK(metrics_without_times(dir.path / "metrics.csv").size() == 12);
  TrainConfig shorter = longer;
  shorter.ppo.total_steps = 4 * 4 * 128;
  CHECK_THROWS_WITH_AS(train(shorter, r, nullptr), doctest::Contains("ppo.total_steps must cover"), Error);
  TrainConfig other = longer;
  other.ppo.gamma = 0.5;
  other.ppo.total_steps = 16 * 4 * 128;
  CHECK_THROWS_WITH_AS(train(other, r, nullptr), doctest::Contains("another ppo.gamma"), Error);
  CHECK(load_run_config(dir.str()).ppo.total_steps == 12 * 4 * 128);
}

TEST_CASE("divergence of every policy kind is caught with its cause; every checkpoint named loads and acts") {
  // Each way a policy breaks: a non-finite parameter, and finite parameters whose action or std is not finite.
  struct Fault {
    const char* what;
    std::function<void(Run&)> apply;
    const char* cause;
  };
  auto first_named = [](Run& run, const std::string& suffix) -> Param<float>& {
    for (Param<float>* p : run.policy->params())
      if (p->name.size() >= suffix.size() && p->name.compare(p->name.size() - suffix.size(), suffix.size(), suffix) == 0)
        return *p;
    FAIL("no parameter named *" << suffix);
    throw 0;
  };
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman, PolicyKind::KoopmanResidual}) {
    const std::vector<Fault> faults = {
        {"nan weight", [](Run& run) {
           Param<float>& p = *run.policy->params().front();
           p.value(0, 0) = NAN;
           p.touch();
         }, "is not finite"},
        {"huge log-std", [&](Run& run) {
           Param<float>& p = first_named(run, "log_std");
           p.value.setConstant(1000);
           p.touch();
         }, "std"},
        {"largest finite actor weights", [&](Run& run) {
           for (Param<float>* p : run.policy->params())
             if (p->name.rfind("actor.", 0) == 0) {
               p->value.setConstant(std::numeric_limits<float>::max());
               p->touch();
             }
         }, "act"},
    };
    for (const Fault& f : faults) {
      CAPTURE(policy_kind_name(kind));
      CAPTURE(std::string(f.what));
      TrainConfig c = small(kind);
      TempDir dir("trainer-diverge");
      TrainerOptions o;
      o.out_dir = dir.str();
      o.inspect = [&](Run& run) {
        if (run.learner->iteration() == 6) f.apply(run);
      };
      TrainSummary s = train(c, o, nullptr);
      CHECK(s.diverged);
      CHECK(s.divergence.find("iteration 6") != std::string::npos);
      CHECK(s.divergence.find(f.cause) != std::string::npos);
      CHECK(s.eval.returns.empty());
      CHECK(read_file(dir.path / "summary.json").find("\"diverged\": true") != std::string::npos);
      REQUIRE_FALSE(s.checkpoints.empty());
      for (const std::string& ckpt : s.checkpoints) {
        CAPTURE(ckpt);
        LoadedPolicy p = load_policy((dir.path / ckpt).string());
        CHECK(divergence_cause(*p.policy).empty());
      }
      // latest holds the last finite state: the start of the iteration that diverged.
      CHECK(nn::Archive::load((dir.path / "checkpoints/latest.koop").string()).get_int("ppo/iteration") == 5);
    }
  }
}

TEST_CASE("the best checkpoint holds the parameters whose rollout earned the best return") {
  TrainConfig c = small(PolicyKind::Mlp);
  TempDir dir("trainer-best");
  TrainerOptions o;
  o.out_dir = dir.str();
  TrainSummary s = train(c, o, nullptr);
  REQUIRE(std::find(s.checkpoints.begin(), s.checkpoints.end(), "checkpoints/best.koop") != s.checkpoints.end());
  const nn::Archive best = nn::Archive::load((dir.path / "checkpoints/best.koop").string());
  const std::int64_t at = best.get_int("ppo/iteration");
  // It is the state at the start of the record iteration, which the run's own metrics identify: the iteration
  // whose rolling mean return is the best, one after the checkpoint's iteration counter.
  CHECK(best.get<double>("trainer/best_return")(0, 0) == doctest::Approx(s.best_return));
  CHECK(at < s.iterations);
}
