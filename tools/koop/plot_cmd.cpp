// `koop plot RUN_DIR...`: learning curves of one or many training runs in one PNG or SVG figure. Runs that differ
// only in their seed become one mean line with a shaded band (unless --each); each run or group gets its own colour
// and a legend entry named after its policy kind (and env, when the figure mixes envs).

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <tuple>

#include <fmt/format.h>

#include "koop/rl/config.hpp"
#include "koop/rl/trainer.hpp"
#include "koop/core/error.hpp"
#include "tools/draw/curves.hpp"
#include "tools/draw/figure.hpp"
#include "tools/draw/picture.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"
#include "tools/koop/format.hpp"

namespace fs = std::filesystem;

namespace koop::cli {

namespace {

struct PlotArgs {
  std::vector<std::string> runs;
  std::string out, metric = "return_mean", x = "steps", band = "minmax", title, size = "800x500";
  bool title_given = false, band_given = false, each = false;
  int smooth = 1;
};

/// One run directory's curve and what it was trained with.
struct RunCurve {
  std::string dir, name;               ///< as given, and its last path component
  std::optional<rl::TrainConfig> config;  ///< absent when config.toml is missing or from another koop
  draw::Curve curve;
};

/// Runs that differ at most in their seed.
struct Group {
  std::vector<const RunCurve*> runs;
  std::string label;
};

std::string base_name(const std::string& dir) {
  std::string d = dir;
  while (d.size() > 1 && d.back() == '/') d.pop_back();
  return fs::path(d).filename().string();
}

/// What the y axis shows for a metrics.csv column.
std::string metric_axis_label(const std::string& metric) {
  static const std::map<std::string, std::string> labels = {
      {"return_mean", "episode return"},
      {"return_min", "episode return (lowest per iteration)"},
      {"return_max", "episode return (highest per iteration)"},
      {"length_mean", "episode length (steps)"},
      {"steps_per_second", "throughput (env steps/s)"},
      {"wall_seconds", "wall time (s)"},
      {"env_steps", "env steps"},
      {"episodes", "episodes finished per iteration"},
      {"rollout_seconds", "rollout time per iteration (s)"},
      {"update_seconds", "update time per iteration (s)"},
      {"lr_scale", "learning-rate scale"},
      {"approx_kl", "approximate KL divergence"},
      {"grad_norm", "gradient norm before clipping"},
      {"grad_norm_actor", "actor gradient norm before clipping"},
      {"grad_norm_critic", "critic gradient norm before clipping"},
      {"grad_norm_koopman", "Koopman-matrix gradient norm before clipping"},
      {"grad_norm_residual", "residual-MLP gradient norm before clipping"},
      {"grad_clipped_fraction", "share of minibatches clipped"},
      {"spectral_radius_a", "spectral radius of A"},
      {"s0_norm", "|S0| (Frobenius)"},
      {"fit_loss", "Koopman fit loss (MSE)"},
      {"recons_loss", "reconstruction loss (MSE)"},
  };
  const auto it = labels.find(metric);
  if (it != labels.end()) return it->second;
  std::string s = metric;
  std::replace(s.begin(), s.end(), '_', ' ');
  return s;
}

/// The grouping key: the whole resolved config except the seed and settings that do not change the learning.
std::string setting_key(const RunCurve& r) {
  if (!r.config) return "dir:" + r.dir;
  rl::TrainConfig c = *r.config;
  c.seed = 0;
  c.threads = 1;
  c.checkpoint_every = 0;
  c.eval_episodes = 0;
  return rl::to_toml(c);
}

RunCurve read_run(const std::string& dir, const std::string& x_column, const std::string& metric) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(fmt::format("{} is not a directory", dir));
  const fs::path metrics = fs::path(dir) / "metrics.csv";
  if (!fs::exists(metrics, ec))
    throw Error(fmt::format("{} has no metrics.csv (is it a run directory made by koop train?)", dir));
  const draw::Table table = draw::read_csv(metrics.string());
  for (const std::string& col : {x_column, metric})
    if (!table.column(col))
      throw Error(fmt::format("{} has no column {} (its columns: {})", metrics.string(), col,
                              join(table.columns)));
  RunCurve r{dir, base_name(dir), std::nullopt, draw::finite_points(*table.column(x_column), *table.column(metric))};
  if (fs::exists(fs::path(dir) / "config.toml", ec)) {
    try {
      r.config = rl::load_run_config(dir);
    } catch (const Error&) {
      // A config this koop cannot read: the run is still plotted, named after its directory.
    }
  }
  return r;
}

/// The longest common prefix of the names, without a trailing seed marker ("bw-koopman-s" -> "bw-koopman").
std::string common_name(const std::vector<const RunCurve*>& runs) {
  std::string prefix = runs.front()->name;
  for (const RunCurve* r : runs) {
    std::size_t n = 0;
    while (n < prefix.size() && n < r->name.size() && prefix[n] == r->name[n]) ++n;
    prefix.resize(n);
  }
  auto trim = [&] {
    while (!prefix.empty() && (prefix.back() == '-' || prefix.back() == '_')) prefix.pop_back();
  };
  trim();
  const auto separator = [](char c) { return c == '-' || c == '_'; };
  if (prefix.size() > 1 && prefix.back() == 's' && separator(prefix[prefix.size() - 2])) prefix.pop_back();
  trim();
  if (!prefix.empty()) return prefix;
  std::string all;
  for (const RunCurve* r : runs) all += (all.empty() ? "" : "+") + r->name;
  return all;
}

/// Legend labels: the policy kind, with the env when the figure mixes envs, and directory names where two
/// groups would otherwise read the same; a group of seeds says how many and what its band shows.
void label_groups(std::vector<Group>& groups, const std::string& band) {
  std::vector<std::string> envs;
  for (const Group& g : groups)
    if (g.runs.front()->config) envs.push_back(g.runs.front()->config->env);
  std::sort(envs.begin(), envs.end());
  const bool mixed_envs = std::unique(envs.begin(), envs.end()) - envs.begin() > 1;
  for (Group& g : groups) {
    const RunCurve& r = *g.runs.front();
    if (!r.config) g.label = common_name(g.runs);
    else
      g.label = (mixed_envs ? r.config->env + " " : "") + rl::policy_kind_name(r.config->policy.kind);
  }
  std::map<std::string, int> uses;
  for (const Group& g : groups) ++uses[g.label];
  for (Group& g : groups) {
    if (uses[g.label] > 1) g.label = common_name(g.runs);
    if (g.runs.size() == 1) continue;
    const char* spread = band == "minmax" ? ", min\u2013max" : band == "std" ? ", \u00b1 std" : "";
    g.label += fmt::format(" ({} seeds{})", g.runs.size(), spread);
  }
}

/// One colour per policy kind when each kind appears once (so figures agree with each other), else in order.
std::vector<draw::Rgb> group_colours(const std::vector<Group>& groups) {
  std::vector<draw::Rgb> colours;
  std::vector<rl::PolicyKind> kinds;
  for (const Group& g : groups)
    if (g.runs.front()->config) kinds.push_back(g.runs.front()->config->policy.kind);
  std::vector<rl::PolicyKind> distinct = kinds;
  std::sort(distinct.begin(), distinct.end());
  const bool by_kind = kinds.size() == groups.size() &&
                       std::unique(distinct.begin(), distinct.end()) == distinct.end();
  for (std::size_t i = 0; i < groups.size(); ++i)
    colours.push_back(draw::palette_colour(by_kind ? static_cast<std::size_t>(kinds[i]) : i));
  return colours;
}

/// Wall time in the unit that keeps its tick labels short.
std::pair<double, std::string> time_unit(double max_seconds) {
  if (max_seconds <= 900) return {1, "s"};
  if (max_seconds <= 10 * 3600) return {60, "min"};
  return {3600, "h"};
}

/// The run directories to read: a sweep directory (one with sweep.toml) stands for every run in its runs/.
std::vector<std::string> expand_sweeps(const std::vector<std::string>& dirs) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const std::string& dir : dirs) {
    if (!fs::exists(fs::path(dir) / "sweep.toml", ec)) {
      out.push_back(dir);
      continue;
    }
    std::vector<std::string> runs;
    for (const fs::directory_entry& e : fs::directory_iterator(fs::path(dir) / "runs", ec))
      if (fs::exists(e.path() / "metrics.csv", ec)) runs.push_back(e.path().string());
    if (runs.empty()) throw Error(fmt::format("sweep {} has no runs with metrics yet", dir));
    std::sort(runs.begin(), runs.end());
    out.insert(out.end(), runs.begin(), runs.end());
  }
  return out;
}

bool any_sweep(const std::vector<std::string>& dirs) {
  std::error_code ec;
  for (const std::string& dir : dirs)
    if (fs::exists(fs::path(dir) / "sweep.toml", ec)) return true;
  return false;
}

int plot(PlotArgs a) {
  if (!a.band_given && any_sweep(a.runs)) a.band = "std";  // the paper's figures: mean +- one std over seeds
  const std::vector<std::string>& known = rl::metric_columns();
  if (std::find(known.begin(), known.end(), a.metric) == known.end())
    throw Error(fmt::format("unknown metric '{}' (known: {})", a.metric, join(known)));
  const std::string out = a.out.empty() ? a.metric + ".png" : a.out;
  draw::picture_format(out);  // a bad extension fails before any reading
  const draw::PictureSize size = draw::parse_size(a.size);
  const std::string x_column = a.x == "time" ? "wall_seconds" : "env_steps";

  std::vector<RunCurve> runs;
  for (const std::string& dir : expand_sweeps(a.runs)) {
    runs.push_back(read_run(dir, x_column, a.metric));
    RunCurve& r = runs.back();
    if (r.curve.x.empty()) {
      std::cerr << fmt::format("koop plot: {} has no {} values yet; left out\n", dir, a.metric);
      runs.pop_back();
      continue;
    }
    r.curve = draw::moving_average(r.curve, a.smooth);
  }
  if (runs.empty()) throw Error(fmt::format("none of the runs has any {} values yet", a.metric));

  std::vector<Group> groups;
  std::map<std::string, std::size_t> group_of;
  for (const RunCurve& r : runs) {
    const auto [it, fresh] = group_of.emplace(a.each ? r.dir : setting_key(r), groups.size());
    if (fresh) groups.emplace_back();
    groups[it->second].runs.push_back(&r);
  }
  label_groups(groups, a.band);
  const std::vector<draw::Rgb> colours = group_colours(groups);

  double x_scale = 1;
  draw::Figure f;
  if (a.x == "time") {
    double max_x = 0;
    for (const RunCurve& r : runs) max_x = std::max(max_x, r.curve.x.back());
    std::string unit;
    std::tie(x_scale, unit) = time_unit(max_x);
    f.x_label = "wall time (" + unit + ")";
  } else {
    f.x_label = "env steps";
    f.x_style = draw::TickStyle::Si;
  }
  f.y_label = metric_axis_label(a.metric);
  if (a.metric == "steps_per_second" || a.metric == "env_steps") f.y_style = draw::TickStyle::Si;
  const draw::Spread spread = a.band == "std" ? draw::Spread::Std : draw::Spread::MinMax;
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const Group& g = groups[i];
    draw::Series s{g.label, colours[i], {}, {}, {}, {}};
    if (g.runs.size() == 1) {
      s.x = g.runs[0]->curve.x;
      s.y = g.runs[0]->curve.y;
    } else {
      std::vector<draw::Curve> curves;
      for (const RunCurve* r : g.runs) curves.push_back(r->curve);
      draw::BandCurve b = draw::combine(curves, spread);
      if (b.x.empty()) throw Error(fmt::format("the runs of '{}' share no range of {}", g.label, x_column));
      s.x = b.x;
      s.y = b.mean;
      if (a.band != "none") {
        s.low = b.low;
        s.high = b.high;
      }
    }
    for (double& v : s.x) v /= x_scale;
    f.series.push_back(std::move(s));
  }

  std::vector<std::string> envs;
  for (const RunCurve& r : runs) envs.push_back(r.config ? r.config->env : "");
  const bool one_env = std::all_of(envs.begin(), envs.end(), [&](const std::string& e) { return e == envs[0]; });
  f.title = a.title_given ? a.title : (one_env ? envs[0] : "");
  if (!a.title_given && a.smooth > 1)
    f.title += fmt::format("{}moving average over {} iterations", f.title.empty() ? "" : ", ", a.smooth);

  draw::write_picture(out, size.width, size.height,
                      [&](cairo_t* cr) { draw::draw_figure(cr, size.width, size.height, f); });
  std::cout << fmt::format("wrote {}: {} of {} run{} in {} curve{}\n", out, a.metric, runs.size(),
                           runs.size() == 1 ? "" : "s", groups.size(), groups.size() == 1 ? "" : "s");
  return 0;
}

/// plot() with every error message starting "plot: ", as koop's other commands word theirs.
int run_plot(const PlotArgs& a) {
  try {
    return plot(a);
  } catch (const Error& e) {
    const std::string msg = e.what();
    throw Error(msg.rfind("plot: ", 0) == 0 ? msg : "plot: " + msg);
  }
}

}  // namespace

void add_plot(CLI::App& app, Runner& run) {
  auto a = std::make_shared<PlotArgs>();
  CLI::App* sub = app.add_subcommand("plot", "learning curves of training runs to a PNG or SVG figure");
  sub->add_option("RUN_DIR", a->runs, "run directories made by koop train, or sweep directories of koop sweep")
      ->required();
  sub->add_option("-o,--out", a->out, "output FILE.png or FILE.svg (default METRIC.png)");
  sub->add_option("--metric", a->metric, "metrics.csv column on the y axis (default return_mean)");
  sub->add_option("--x", a->x, "x axis: steps (env steps) or time (wall time)")
      ->check(CLI::IsMember({"steps", "time"}));
  add_number(sub, "--smooth", a->smooth, {1, 1000000}, "moving average over N iterations (default 1: none)");
  sub->add_option("--band", a->band, "spread over seeds: minmax, std or none (default minmax; std for sweeps)")
      ->check(CLI::IsMember({"minmax", "std", "none"}));
  sub->add_flag("--each", a->each, "one curve per run, also for seeds of one setting (no mean, no band)");
  sub->add_option("--title", a->title, "title (default: the env, when all runs share one)");
  sub->add_option("--size", a->size, "picture size WIDTHxHEIGHT in pixels (default 800x500)");
  sub->callback([a, sub, &run] {
    a->title_given = sub->count("--title") > 0;
    a->band_given = sub->count("--band") > 0;
    run = [a] { return run_plot(*a); };
  });
}

}  // namespace koop::cli
