// Training from C++ instead of the command line: the built-in Pendulum settings, a Koopman policy, a few PPO
// iterations, each printed as it ends. Run: ppo_pendulum [iterations] (the run goes to ./ppo_pendulum-run/).
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "koop/rl/config.hpp"
#include "koop/rl/trainer.hpp"

using namespace koop;

int main(int argc, char** argv) {
  const int iterations = argc > 1 ? std::atoi(argv[1]) : 10;
  try {
    rl::TrainConfig config;
    config.env = "Pendulum";
    rl::apply_toml(config, rl::builtin_config("Pendulum"), "<built-in Pendulum>");
    config.policy.kind = rl::PolicyKind::Koopman;
    config.ppo.total_steps = std::int64_t{iterations} * config.ppo.num_envs * config.ppo.num_steps;
    config.eval_episodes = 2;

    rl::TrainerOptions options;
    options.out_dir = "ppo_pendulum-run";
    options.force = true;
    const rl::TrainSummary summary = rl::train(config, options, [](const rl::IterationStats& s, const rl::TrainProgress& p) {
      std::printf("iteration %3d  recent return %8.1f  (%zu episodes ended)\n", s.iteration, p.recent_return,
                  s.episode_returns.size());
    });
    std::printf("evaluation: %.1f over %zu episodes\n", summary.eval.mean_return, summary.eval.returns.size());
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "ppo_pendulum: %s\n", e.what());
    return 2;
  }
}
