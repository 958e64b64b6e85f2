// Mutation fuzzing of the config loader, the checkpoint reader and the sweep's grid file, deterministic from a fixed
// seed. The property for every input: koop::Error or success — never another exception, a crash, a hang or undefined
// behaviour (the sanitizer build runs this too) — and what is accepted is usable: a config reads back to itself, a
// checkpoint's policy acts finitely and its run goes on, a grid reads back as written.

#include <doctest/doctest.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "fuzz/mutator.hpp"
#include "koop/nn/archive.hpp"
#include "koop/rl/run.hpp"
#include "koop/rl/trainer.hpp"
#include "tools/koop/sweep_grid.hpp"

using namespace koop;
using namespace koop::rl;
using namespace koop::fuzz;
namespace fs = std::filesystem;

namespace {

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> corpus(const std::string& kind) {
  std::vector<std::string> out;
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(fs::path(KOOP_FUZZ_CORPUS) / kind)) files.push_back(e.path());
  std::sort(files.begin(), files.end());  // directory order is not fixed; the fuzz sequence must be
  for (const fs::path& p : files) out.push_back(read_file(p));
  return out;
}

std::vector<std::string> toml_dictionary() {
  std::vector<std::string> d = {"[env]\n", "[policy]\n", "[koopman]\n", "[train]\n", "[ppo]\n", "[env.options]\n", " = ",
                                "\"", "'''", "nan", "+inf", "-inf", "1e400", "9223372036854775807",
                                "-9223372036854775808", "4294967296", "2147483648", "0", "-1", "0.0", "[1, 2]", "[]",
                                "true", "false", "{ a = 1 }", "\n", "#", ".", ","};
  for (const std::string& key : config_keys()) d.push_back(key.substr(key.find('.') + 1) + " = ");
  return d;
}

/// The config loader on `text`: an Error, or a config that validates and reads back to itself.
void check_config_text(const std::string& text) {
  TrainConfig c;
  try {
    apply_toml(c, text, "fuzz.toml");
    validate(c);
  } catch (const Error&) {
    return;
  }
  TrainConfig back;
  apply_toml(back, to_toml(c), "resolved");
  CHECK(to_toml(back) == to_toml(c));
}

/// A tiny run whose checkpoints are a few kilobytes.
TrainConfig tiny(PolicyKind kind) {
  TrainConfig c;
  apply_toml(c, builtin_config("Pendulum"), "Pendulum");
  c.policy.kind = kind;
  c.policy.actor_hidden = {4};
  c.policy.critic_hidden = {4};
  c.policy.koopman.latent_dim = 2;
  c.policy.koopman.phi_hidden = {4};
  c.policy.koopman.decoder_hidden = {4};
  c.ppo.num_steps = 16;
  c.ppo.total_steps = 4 * 16;
  c.ppo.num_minibatches = 1;
  c.ppo.update_epochs = 1;
  c.eval_episodes = 0;
  return c;
}

/// How deep the cases got: a fuzzer whose inputs all fail the first check tests nothing.
struct Depth {
  long parsed = 0, policies = 0, resumed = 0;
};

/// The checkpoint readers on `bytes`: each an Error, or a policy that acts finitely and a run that goes on.
void check_checkpoint_bytes(const std::string& bytes, const fs::path& file, Depth& depth) {
  try {
    nn::Archive::from_bytes(bytes, "fuzz.koop");
  } catch (const Error&) {
    return;
  }
  ++depth.parsed;
  { std::ofstream(file, std::ios::binary) << bytes; }
  try {
    LoadedPolicy p = load_policy(file.string());
    CHECK(divergence_cause(*p.policy).empty());
    ++depth.policies;
  } catch (const Error&) {
  }
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman}) {
    std::unique_ptr<Run> run = make_run(tiny(kind));
    try {
      load_checkpoint(file.string(), *run);
    } catch (const Error&) {
      continue;
    }
    ++depth.resumed;
    // Accepted: the run must go on. An iteration may still fail on what the file held, but only with an error.
    try {
      run->learner->iterate();
    } catch (const Error&) {
    }
  }
}

struct TempDir {
  TempDir() : path(fs::temp_directory_path() / ("koop-fuzz-" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  fs::path path;
};

}  // namespace

TEST_CASE("fuzz: the TOML config loader") {
  std::vector<std::string> seeds = corpus("config");
  REQUIRE(seeds.size() >= 3);
  seeds.push_back(to_toml(TrainConfig()));
  for (const std::string& name : builtin_config_names()) seeds.push_back(builtin_config(name));
  for (const std::string& s : seeds) check_config_text(s);
  Mutator m(0xc0ffee, toml_dictionary(), 6);
  const Budget budget;
  const auto t0 = Clock::now();
  long cases = 0;
  for (; cases < budget.iterations; ++cases) {
    if (std::chrono::duration<double>(Clock::now() - t0).count() > budget.seconds) break;
    const std::string input = m.mutate(seeds[static_cast<std::size_t>(cases) % seeds.size()], seeds);
    INFO("case " << cases << ":\n" << input);
    try {
      check_config_text(input);
    } catch (const std::exception& e) {
      FAIL("not a koop::Error: " << e.what());
    }
  }
  MESSAGE(cases << " config cases");
  CHECK(cases >= std::min<long>(budget.iterations, 100));
}

TEST_CASE("fuzz: the checkpoint reader") {
  TempDir tmp;
  std::vector<std::string> seeds = corpus("checkpoint");
  REQUIRE(seeds.size() >= 2);
  // Fresh checkpoints of this build too, so that the corpus never falls behind the format.
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::KoopmanResidual}) {
    TrainerOptions o;
    o.out_dir = (tmp.path / ("run-" + policy_kind_name(kind))).string();
    train(tiny(kind), o, nullptr);
    seeds.push_back(read_file(fs::path(o.out_dir) / "checkpoints/latest.koop"));
  }
  Mutator m(0xbadc0de, {"KOOPARCH", std::string(8, '\0'), std::string(8, '\xff'), "meta/config", "ppo/iteration",
                        "koop-checkpoint", "[ppo]\nnum_envs = 0\n"},
            1);
  const Budget budget;
  const auto t0 = Clock::now();
  const fs::path file = tmp.path / "case.koop";
  long cases = 0;
  Rng coin(7);
  Depth depth;
  for (; cases < budget.iterations; ++cases) {
    if (std::chrono::duration<double>(Clock::now() - t0).count() > budget.seconds) break;
    std::string input = m.mutate(seeds[static_cast<std::size_t>(cases) % seeds.size()], seeds);
    if (coin.uniform() < 0.8) fix_checksum(input);
    INFO("case " << cases << " (" << input.size() << " bytes)");
    try {
      check_checkpoint_bytes(input, file, depth);
    } catch (const std::exception& e) {
      FAIL("not a koop::Error: " << e.what());
    }
  }
  MESSAGE(cases << " checkpoint cases: " << depth.parsed << " parsed, " << depth.policies << " policies loaded, "
                << depth.resumed << " runs resumed");
  CHECK(cases >= std::min<long>(budget.iterations, 50));
  CHECK(depth.parsed > cases / 10);  // the checksum fix-up lets most mutations reach the parser
}

TEST_CASE("every field of a checkpoint, set to an absurd value, is refused or harmless") {
  TempDir tmp;
  for (PolicyKind kind : {PolicyKind::Mlp, PolicyKind::Koopman}) {
    CAPTURE(policy_kind_name(kind));
    TrainerOptions o;
    o.out_dir = (tmp.path / "run").string();
    o.force = true;
    train(tiny(kind), o, nullptr);
    const nn::Archive good = nn::Archive::load((fs::path(o.out_dir) / "checkpoints/latest.koop").string());
    const fs::path file = tmp.path / "field.koop";
    Depth depth;
    for (const std::string& name : good.names()) {
      CAPTURE(name);
      std::vector<nn::Archive> variants;
      auto variant = [&](auto&& change) {
        nn::Archive a = good;
        change(a);
        variants.push_back(std::move(a));
      };
      if (good.has_matrix<float>(name) || good.has_matrix<double>(name)) {
        for (double v : std::initializer_list<double>{NAN, INFINITY, -INFINITY, 1e300, -1e300, 0.0, -1.0}) {
          variant([&](nn::Archive& a) {
            if (good.has_matrix<float>(name))
              a.put<float>(name, Matrix<float>::Constant(good.get<float>(name).rows(), good.get<float>(name).cols(),
                                                          static_cast<float>(v)));
            else
              a.put<double>(name, Matrix<double>::Constant(good.get<double>(name).rows(), good.get<double>(name).cols(), v));
          });
        }
        variant([&](nn::Archive& a) { a.put<double>(name, Matrix<double>(0, 0)); });
        variant([&](nn::Archive& a) { a.put<float>(name, Matrix<float>::Ones(3, 7)); });
      } else if (good.has(name)) {
        try {
          good.get_int(name);
          for (std::int64_t v : {std::int64_t{-1}, std::int64_t{0}, std::int64_t{1} << 40, INT64_MIN, INT64_MAX})
            variant([&](nn::Archive& a) { a.put_int(name, v); });
        } catch (const Error&) {
          for (const char* t : {"", "garbage", "[ppo]\nnum_envs = 100000\n"})
            variant([&](nn::Archive& a) { a.put_text(name, t); });
        }
      }
      for (const nn::Archive& a : variants) check_checkpoint_bytes(a.to_bytes(), file, depth);
    }
  }
}

TEST_CASE("fuzz: the sweep grid's writer and reader round trip any strings") {
  TempDir tmp;
  const std::vector<std::string> seeds = {"Pendulum", "koopman", "ppo.max_grad_norm", "0.5", "[64,64]", "a\"b",
                                          "c\\d", "\xc3\xa9\xe2\x82\xac", "", "paper/Button.toml", "x = 1"};
  Mutator m(0x5eed, {"\"", "\\", "'''", "\"\"\"", "\n", "\\u0000", "[", "]", "=", "#", ",", "\xc3\xa9", "\xff", "\x01"},
            4);
  Rng pick(11);
  const Budget budget;
  const auto t0 = Clock::now();
  const fs::path file = tmp.path / "grid.toml";
  long cases = 0, written = 0;
  auto some = [&](std::uint64_t at_most) {
    std::vector<std::string> out(1 + pick.below(at_most));
    for (std::string& v : out) v = m.mutate(seeds[pick.below(seeds.size())], seeds);
    return out;
  };
  for (; cases < budget.iterations / 4; ++cases) {
    if (std::chrono::duration<double>(Clock::now() - t0).count() > budget.seconds) break;
    cli::SweepGrid g;
    g.envs = some(2);
    g.policies = some(2);
    for (std::uint64_t i = 0, n = pick.below(3); i < n; ++i) g.axes.push_back({some(1).front(), some(3)});
    g.seeds = {static_cast<std::int64_t>(pick.below(1000))};
    g.config = pick.below(2) ? some(1).front() : "";
    g.steps = static_cast<std::int64_t>(pick.below(3) * 4096);
    INFO("case " << cases);
    std::string text;
    try {
      text = cli::grid_toml(g);
    } catch (const Error&) {
      continue;  // text TOML cannot hold (not UTF-8): refused, in one line
    } catch (const std::exception& e) {
      FAIL("grid_toml: not a koop::Error: " << e.what());
    }
    INFO(text);
    { std::ofstream(file, std::ios::binary) << text; }
    cli::SweepGrid back;
    try {
      cli::apply_grid_file(back, file.string());
    } catch (const Error& e) {
      // Only a grid that repeats a --set key may fail to read back (TOML refuses a key twice).
      bool repeated = false;
      for (std::size_t i = 0; i < g.axes.size(); ++i)
        for (std::size_t j = 0; j < i; ++j) repeated = repeated || g.axes[i].key == g.axes[j].key;
      CHECK_MESSAGE(repeated, "a written grid does not read back: " << e.what());
      continue;
    } catch (const std::exception& e) {
      FAIL("apply_grid_file: not a koop::Error: " << e.what());
    }
    ++written;
    std::sort(g.axes.begin(), g.axes.end(), [](const auto& a, const auto& b) { return a.key < b.key; });
    CHECK(back.envs == g.envs);
    CHECK(back.policies == g.policies);
    CHECK(back.seeds == g.seeds);
    CHECK(back.config == g.config);
    CHECK(back.steps == g.steps);
    REQUIRE(back.axes.size() == g.axes.size());
    for (std::size_t i = 0; i < g.axes.size(); ++i) {
      CHECK(back.axes[i].key == g.axes[i].key);
      CHECK(back.axes[i].values == g.axes[i].values);
    }
  }
  MESSAGE(cases << " grid cases, " << written << " written and read back");
  CHECK(written > cases / 4);
}
