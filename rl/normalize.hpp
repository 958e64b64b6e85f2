#pragma once
// Running statistics for observation normalisation and reward scaling, as in the best-known PPO setups:
// observations are standardised by a running mean and variance and clipped to +-clip; rewards are divided by the
// running standard deviation of the discounted return and clipped.

#include "koop/core/eigen.hpp"

#include <string>

#include "koop/nn/archive.hpp"

namespace koop::rl {

/// Mean and variance of everything seen so far, merged batch by batch (parallel-variance formula).
class RunningMeanStd {
 public:
  explicit RunningMeanStd(Eigen::Index dim = 1);
  /// Merges a batch with one sample per row.
  void update(const Eigen::Ref<const Eigen::MatrixXd>& batch);
  /// Merges one sample.
  void update_one(const Eigen::Ref<const Eigen::VectorXd>& x);
  const Eigen::VectorXd& mean() const { return mean_; }
  const Eigen::VectorXd& var() const { return var_; }
  double count() const { return count_; }
  /// Writes mean, var and count under prefix.
  void save(nn::Archive& a, const std::string& prefix) const;
  /// Reads what save() wrote; throws koop::Error on a missing entry or another dimension.
  void load(const nn::Archive& a, const std::string& prefix);

 private:
  Eigen::VectorXd mean_, var_;
  double count_ = 1e-4;  // a tiny prior count, so the first batch defines the statistics
};

/// Standardises observations with running statistics and clips them: clamp((x - mean) / sqrt(var + eps), +-clip).
class ObsNormalizer {
 public:
  /// Added to the variance before the square root, so a constant observation does not divide by zero.
  static constexpr double kVarEpsilon = 1e-8;

  ObsNormalizer(Eigen::Index dim, double clip, bool enabled);
  /// Adds a batch (rows) to the statistics (no-op when disabled).
  void update(const Eigen::Ref<const Eigen::MatrixXd>& batch);
  /// Writes the normalised, clipped batch as float (a copy when disabled).
  void normalize(const Eigen::Ref<const Eigen::MatrixXd>& batch, Eigen::Ref<Eigen::MatrixXf> out) const;
  bool enabled() const { return enabled_; }
  /// The bound the normalised observation is clipped to (+-clip).
  double clip() const { return clip_; }
  const RunningMeanStd& stats() const { return rms_; }
  void save(nn::Archive& a, const std::string& prefix) const { rms_.save(a, prefix); }
  void load(const nn::Archive& a, const std::string& prefix) { rms_.load(a, prefix); }

 private:
  RunningMeanStd rms_;
  double clip_;
  bool enabled_;
};

/// Scales rewards by the running standard deviation of each env's discounted return, then clips.
class RewardScaler {
 public:
  RewardScaler(int num_envs, double gamma, double clip, bool enabled);
  /// Scales one step's rewards (N) in place, updating the statistics; `done` ends an env's return.
  void scale(Eigen::Ref<Eigen::VectorXd> rewards, const Eigen::Array<bool, Eigen::Dynamic, 1>& done);
  void save(nn::Archive& a, const std::string& prefix) const;
  void load(const nn::Archive& a, const std::string& prefix);

 private:
  RunningMeanStd rms_;
  Eigen::VectorXd returns_;
  double gamma_, clip_;
  bool enabled_;
};

}  // namespace koop::rl
