// `koop render`: runs a checkpoint's policy (or random or zero actions, to look at an env on its own) and draws
// every frame from the env's scene with cairo, with the step, the return so far and the action written over it,
// into PNG frames, a GIF or an MP4.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <iostream>
#include <memory>
#include <optional>

#include <fmt/format.h>

#include "koop/envs/registry.hpp"
#include "koop/rl/evaluate.hpp"
#include "koop/rl/run.hpp"
#include "koop/core/error.hpp"
#include "koop/core/rng.hpp"
#include "tools/draw/cairo_handles.hpp"
#include "tools/draw/picture.hpp"
#include "tools/draw/scene_painter.hpp"
#include "tools/draw/video.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"
#include "tools/koop/format.hpp"

namespace koop::cli {

namespace {

struct RenderArgs {
  std::string checkpoint, env, out, actions = "random", size = "600x400";
  int episodes = 1, every = 1, max_steps = 0;
  double fps = 0;
  std::int64_t seed = 1;
  bool sample = false, actions_given = false;
};

std::atomic<int> g_interrupted{0};  ///< the stop signal that came, or 0

extern "C" void on_render_stop(int sig) { g_interrupted = sig; }

/// Ctrl-C, SIGTERM and SIGHUP stop a render between frames (`handler`), or end it as by default (SIG_DFL).
void handle_render_stops(void (*handler)(int)) {
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) std::signal(sig, handler);
}

/// Where the actions come from.
struct Actor {
  std::optional<rl::LoadedPolicy> policy;
  std::optional<rl::PolicyActor> stepper;  ///< runs `policy` as koop eval does
  std::string mode;  ///< "policy", "random" or "zero"
  bool sample = false;

  std::string describe() const {
    if (policy) return rl::policy_kind_name(policy->config.policy.kind) + (sample ? " (sampled)" : "");
    return mode + " actions";
  }
};

/// The env, the policy and everything else the rollout needs, checked before any frame is drawn.
struct Setup {
  std::unique_ptr<envs::Env> env;
  Actor actor;
  double fps = 0;
};

Setup prepare(const RenderArgs& a) {
  Setup s;
  if (a.checkpoint.empty()) {
    if (a.env.empty())
      throw Error("give --checkpoint PATH, or --env NAME to render " + a.actions + " actions (known envs: " +
                  join(envs::env_names()) + ")");
    if (a.sample) throw Error("--sample needs a --checkpoint (without one the actions are random or zero)");
    s.env = envs::make_env(a.env);
    s.actor.mode = a.actions;
  } else {
    if (a.actions_given) throw Error("--actions is for rendering without a checkpoint");
    s.actor.policy = rl::load_policy(a.checkpoint);
    const rl::TrainConfig& c = s.actor.policy->config;
    // Another env (e.g. the hardcore walker) starts from its own options, not those the policy trained with.
    s.env = a.env.empty() || a.env == c.env ? envs::make_env(c.env, c.env_options) : envs::make_env(a.env);
    const envs::EnvSpec& want = s.actor.policy->spec;
    const envs::EnvSpec& got = s.env->spec();
    if (got.obs_dim != want.obs_dim || got.act_dim != want.act_dim)
      throw Error(fmt::format("the policy in {} is for {} ({} observations, {} actions); {} has {} and {}",
                              a.checkpoint, c.env, want.obs_dim, want.act_dim, got.name, got.obs_dim, got.act_dim));
    s.actor.stepper.emplace(*s.actor.policy->policy, *s.actor.policy->obs_norm, want.obs_dim, want.act_dim);
    s.actor.mode = "policy";
    s.actor.sample = a.sample;
  }
  if (a.max_steps > 0 && a.max_steps < s.env->spec().max_episode_steps) s.env->set_max_episode_steps(a.max_steps);
  // Real time by default: one frame per `every` steps of dt simulated seconds.
  s.fps = a.fps > 0 ? a.fps : 1 / (s.env->spec().dt * a.every);
  return s;
}

/// Chooses the action for the current observation.
void choose_action(Actor& actor, const envs::EnvSpec& spec, const Eigen::VectorXd& obs, Rng& rng,
                   Eigen::VectorXd& action) {
  if (actor.stepper) {
    actor.stepper->act(obs, !actor.sample, rng, action);
    return;
  }
  for (Eigen::Index j = 0; j < spec.act_dim; ++j) {
    const double lo = spec.act_low(j), hi = spec.act_high(j);
    const bool bounded = std::isfinite(lo) && std::isfinite(hi);
    action(j) = actor.mode == "zero" ? 0.0 : bounded ? rng.uniform(lo, hi) : rng.normal();
  }
}

/// The action as the env applies it: clipped into its bounds, as step() clips it.
std::string applied_action_text(const Eigen::VectorXd& action, const envs::EnvSpec& spec) {
  std::string s;
  for (Eigen::Index j = 0; j < action.size(); ++j)
    s += fmt::format("{}{:+.2f}", j ? " " : "", std::clamp(action(j), spec.act_low(j), spec.act_high(j)));
  return s;
}

/// Thrown when Ctrl-C stops a render; the partial output is removed on the way out.
struct Interrupted {};

int render(const RenderArgs& a) {
  const draw::VideoFormat format = draw::video_format(a.out);  // a bad name fails before the checkpoint is read
  const draw::PictureSize size = draw::parse_size(a.size);
  Setup s = prepare(a);
  const envs::EnvSpec& spec = s.env->spec();
  std::unique_ptr<draw::FrameSink> sink = draw::open_frame_sink(a.out, size.width, size.height, s.fps);
  std::cout << fmt::format("koop render: {} with {}, {} episode{} -> {}\n", spec.name, s.actor.describe(),
                           a.episodes, a.episodes == 1 ? "" : "s", a.out)
            << std::flush;

  draw::ImageCanvas canvas(size.width, size.height);
  const double font = std::max(11.0, 13.0 * size.height / 400.0);  // legible in small GIFs too
  const int hold_copies = std::max(1, static_cast<int>(std::lround(0.6 * s.fps)));  // pause on each episode's end
  Rng rng(static_cast<std::uint64_t>(a.seed));
  Eigen::VectorXd obs(spec.obs_dim), action = Eigen::VectorXd::Zero(spec.act_dim);
  std::vector<double> returns;
  long frames = 0, held = 0;
  auto draw_frame = [&](const std::vector<std::string>& lines, int copies) {
    if (g_interrupted) throw Interrupted{};
    draw::paint_scene(canvas.cr(), size.width, size.height, s.env->scene());
    draw::paint_text_panel(canvas.cr(), lines, font);
    sink->add(canvas.surface.get(), copies);
    ++frames;
    held += copies;
  };
  const std::string heading = fmt::format("{}  {}", spec.name, s.actor.describe());
  for (int e = 1; e <= a.episodes; ++e) {
    // The same episode seeds as koop eval --seed, so a render shows the episodes eval scores.
    s.env->reset_into(rng.next(), obs);
    double total = 0;
    const std::string episode = a.episodes > 1 ? fmt::format("  episode {}/{}", e, a.episodes) : "";
    for (;;) {
      choose_action(s.actor, spec, obs, rng, action);
      const int step = s.env->elapsed_steps();
      if (step % a.every == 0)
        draw_frame({heading + episode, fmt::format("step {:4}   return {:8.1f}", step, total),
                    "action " + applied_action_text(action, spec)},
                   1);
      const envs::StepInfo info = s.env->step_into(action, obs);
      total += info.reward;
      if (!info.done()) continue;
      const char* why = info.physics_error ? "physics error" : info.terminated ? "terminated" : "time limit";
      draw_frame({heading + episode, fmt::format("step {:4}   return {:8.1f}", s.env->elapsed_steps(), total),
                  fmt::format("episode over ({})", why)},
                 hold_copies);
      break;
    }
    returns.push_back(total);
  }
  sink->finish();
  std::string list;
  for (double r : returns) list += fmt::format("{}{:.1f}", list.empty() ? "" : ", ", r);
  const std::string length = format == draw::VideoFormat::PngFrames
                                 ? ""
                                 : fmt::format(", {:.1f} s at {:.3g} fps", static_cast<double>(held) / s.fps, s.fps);
  std::cout << fmt::format("wrote {}: {} frames{}; episode return{} {}\n", a.out, frames, length,
                           returns.size() == 1 ? "" : "s", list);
  if (!sink->note().empty()) std::cout << "note: " << sink->note() << "\n";
  return 0;
}

/// render() with every error message starting "render: ", and a stop signal removing the partial output (exit
/// 128 + the signal).
int run_render(const RenderArgs& a) {
  g_interrupted = 0;
  handle_render_stops(on_render_stop);
  const auto stopped = [] {
    std::cerr << "koop: render: interrupted; nothing written\n";
    return 128 + g_interrupted.load();
  };
  try {
    const int status = render(a);
    handle_render_stops(SIG_DFL);
    return status;
  } catch (const Interrupted&) {
    return stopped();
  } catch (const Error& e) {
    if (g_interrupted) return stopped();  // the encoder saw the signal first
    const std::string msg = e.what();
    throw Error(msg.rfind("render: ", 0) == 0 ? msg : "render: " + msg);
  }
}

}  // namespace

void add_render(CLI::App& app, Runner& run) {
  auto a = std::make_shared<RenderArgs>();
  CLI::App* sub = app.add_subcommand("render", "draw a policy's episodes to PNG frames, a GIF or an MP4");
  sub->add_option("--checkpoint", a->checkpoint, "checkpoint file (RUN_DIR/checkpoints/best.koop); without one, "
                                                 "--env is rendered with --actions");
  sub->add_option("--env", a->env, "environment (default: the checkpoint's)");
  sub->add_option("-o,--out", a->out, "FILE.gif, FILE.mp4, or DIR/ for PNG frames")->required();
  add_number(sub, "--episodes", a->episodes, {1, 10000}, "episodes to render one after another (default 1)");
  add_number(sub, "--seed", a->seed, 0, "seed of the episodes, as in koop eval (default 1)");
  sub->add_option("--actions", a->actions, "without a checkpoint: random or zero (default random)")
      ->check(CLI::IsMember({"random", "zero"}));
  sub->add_flag("--sample", a->sample, "sample the policy's actions instead of taking its mean action");
  add_number(sub, "--max-steps", a->max_steps, {1, 1000000000}, "end each episode after at most N steps");
  add_number(sub, "--every", a->every, {1, 1000000}, "draw every K-th step (default 1; 2 halves the frames)");
  add_number(sub, "--fps", a->fps, {0.0, 1000.0, true}, "frames per second of the video (default: real time)");
  sub->add_option("--size", a->size, "frame size WIDTHxHEIGHT in pixels (default 600x400)");
  sub->callback([a, sub, &run] {
    a->actions_given = sub->count("--actions") > 0;
    run = [a] { return run_render(*a); };
  });
}

}  // namespace koop::cli
