#include "koop/rl/normalize.hpp"

#include <cmath>

#include <fmt/format.h>

#include "koop/core/error.hpp"

namespace koop::rl {

RunningMeanStd::RunningMeanStd(Eigen::Index dim) : mean_(Eigen::VectorXd::Zero(dim)), var_(Eigen::VectorXd::Ones(dim)) {}

void RunningMeanStd::update(const Eigen::Ref<const Eigen::MatrixXd>& batch) {
  const auto n = static_cast<double>(batch.rows());
  if (n == 0) return;
  const Eigen::VectorXd batch_mean = batch.colwise().mean().transpose();
  const Eigen::VectorXd batch_var = (batch.rowwise() - batch_mean.transpose()).array().square().colwise().mean().transpose();
  const Eigen::VectorXd delta = batch_mean - mean_;
  const double total = count_ + n;
  mean_ += delta * (n / total);
  var_ = (var_ * count_ + batch_var * n + delta.array().square().matrix() * (count_ * n / total)) / total;
  count_ = total;
}

void RunningMeanStd::update_one(const Eigen::Ref<const Eigen::VectorXd>& x) {
  const double total = count_ + 1;
  const Eigen::VectorXd delta = x - mean_;
  mean_ += delta / total;
  var_ = (var_ * count_ + delta.array().square().matrix() * (count_ / total)) / total;
  count_ = total;
}

void RunningMeanStd::save(nn::Archive& a, const std::string& prefix) const {
  a.put<double>(prefix + "mean", mean_);
  a.put<double>(prefix + "var", var_);
  a.put<double>(prefix + "count", Matrix<double>::Constant(1, 1, count_));
}

void RunningMeanStd::load(const nn::Archive& a, const std::string& prefix) {
  const Matrix<double>& mean = a.get<double>(prefix + "mean");
  const Matrix<double>& var = a.get<double>(prefix + "var");
  const Matrix<double>& count = a.get<double>(prefix + "count");
  if (mean.rows() != mean_.rows() || var.rows() != var_.rows() || mean.cols() != 1 || var.cols() != 1)
    throw Error(fmt::format("'{}' has dimension {} in the file but {} here", prefix, mean.rows(), mean_.rows()));
  if (count.size() != 1 || !(count(0, 0) > 0) || !std::isfinite(count(0, 0)))
    throw Error(fmt::format("'{}count' must be one positive finite number", prefix));
  if (!mean.allFinite() || !var.allFinite() || (var.array() < 0).any())
    throw Error(fmt::format("'{}' holds a non-finite mean or a negative variance", prefix));
  mean_ = mean.col(0);
  var_ = var.col(0);
  count_ = count(0, 0);
}

ObsNormalizer::ObsNormalizer(Eigen::Index dim, double clip, bool enabled) : rms_(dim), clip_(clip), enabled_(enabled) {}

void ObsNormalizer::update(const Eigen::Ref<const Eigen::MatrixXd>& batch) {
  if (enabled_) rms_.update(batch);
}

void ObsNormalizer::normalize(const Eigen::Ref<const Eigen::MatrixXd>& batch, Eigen::Ref<Eigen::MatrixXf> out) const {
  if (!enabled_) {
    out = batch.cast<float>();
    return;
  }
  const Eigen::ArrayXd inv_std = (rms_.var().array() + kVarEpsilon).rsqrt();
  for (Eigen::Index i = 0; i < batch.rows(); ++i)
    out.row(i) = ((batch.row(i).transpose().array() - rms_.mean().array()) * inv_std)
                     .max(-clip_)
                     .min(clip_)
                     .cast<float>()
                     .transpose();
}

RewardScaler::RewardScaler(int num_envs, double gamma, double clip, bool enabled)
    : rms_(1), returns_(Eigen::VectorXd::Zero(num_envs)), gamma_(gamma), clip_(clip), enabled_(enabled) {}

void RewardScaler::scale(Eigen::Ref<Eigen::VectorXd> rewards, const Eigen::Array<bool, Eigen::Dynamic, 1>& done) {
  if (!enabled_) return;
  returns_ = returns_ * gamma_ + rewards;
  rms_.update(returns_);
  const double inv_std = 1.0 / std::sqrt(rms_.var()(0) + 1e-8);
  rewards = (rewards * inv_std).cwiseMax(-clip_).cwiseMin(clip_);
  for (Eigen::Index i = 0; i < returns_.size(); ++i)
    if (done(i)) returns_(i) = 0;
}

void RewardScaler::save(nn::Archive& a, const std::string& prefix) const {
  rms_.save(a, prefix);
  a.put<double>(prefix + "returns", returns_);
}

void RewardScaler::load(const nn::Archive& a, const std::string& prefix) {
  rms_.load(a, prefix);
  const Matrix<double>& r = a.get<double>(prefix + "returns");
  if (r.rows() != returns_.rows() || r.cols() != 1 || !r.allFinite())
    throw Error(fmt::format("'{}returns' is for {} envs, this run has {}", prefix, r.rows(), returns_.rows()));
  returns_ = r.col(0);
}

}  // namespace koop::rl
