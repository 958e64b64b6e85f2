#include "koop/rl/replay_buffer.hpp"

#include <fmt/format.h>

#include "koop/core/error.hpp"

namespace koop::rl {

ReplayBuffer::ReplayBuffer(std::int64_t capacity, Index obs_dim, Index act_dim) : capacity_(capacity) {
  if (capacity < 1 || obs_dim < 1 || act_dim < 1)
    throw Error(fmt::format("ReplayBuffer: capacity, obs_dim and act_dim must be positive (got {}, {}, {})", capacity,
                            obs_dim, act_dim));
  obs_.resize(capacity, obs_dim);
  next_obs_.resize(capacity, obs_dim);
  actions_.resize(capacity, act_dim);
  rewards_.resize(capacity);
  terminals_.resize(capacity);
}

void ReplayBuffer::add(const Eigen::Ref<const Eigen::RowVectorXf>& obs,
                       const Eigen::Ref<const Eigen::RowVectorXf>& action, float reward,
                       const Eigen::Ref<const Eigen::RowVectorXf>& next_obs, bool terminal) {
  obs_.row(head_) = obs;
  actions_.row(head_) = action;
  next_obs_.row(head_) = next_obs;
  rewards_(head_) = reward;
  terminals_(head_) = terminal ? 1.0f : 0.0f;
  head_ = (head_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
}

void ReplayBuffer::sample(Rng& rng, Index n, ReplayBatch& out) const {
  if (size_ == 0) throw Error("ReplayBuffer::sample: the buffer is empty");
  out.obs.resize(n, obs_.cols());
  out.next_obs.resize(n, obs_.cols());
  out.actions.resize(n, actions_.cols());
  out.rewards.resize(n, 1);
  out.terminals.resize(n, 1);
  for (Index i = 0; i < n; ++i) {
    const auto k = static_cast<Index>(rng.below(static_cast<std::uint64_t>(size_)));
    out.obs.row(i) = obs_.row(k);
    out.next_obs.row(i) = next_obs_.row(k);
    out.actions.row(i) = actions_.row(k);
    out.rewards(i, 0) = rewards_(k);
    out.terminals(i, 0) = terminals_(k);
  }
}

void ReplayBuffer::save(nn::Archive& a, const std::string& prefix, bool contents) const {
  a.put_int(prefix + "capacity", capacity_);
  a.put_int(prefix + "size", contents ? size_ : 0);
  a.put_int(prefix + "head", contents ? head_ : 0);
  if (!contents) return;
  // The filled part only: rows [0, size). Row-major storage goes into the archive as its transpose (column-major).
  const Index s = size_;
  a.put<float>(prefix + "obs", obs_.topRows(s).transpose());
  a.put<float>(prefix + "actions", actions_.topRows(s).transpose());
  a.put<float>(prefix + "next_obs", next_obs_.topRows(s).transpose());
  a.put<float>(prefix + "rewards", rewards_.head(s));
  a.put<float>(prefix + "terminals", terminals_.head(s));
}

void ReplayBuffer::load(const nn::Archive& a, const std::string& prefix) {
  const std::int64_t capacity = a.get_int(prefix + "capacity"), size = a.get_int(prefix + "size"),
                     head = a.get_int(prefix + "head");
  if (capacity != capacity_)
    throw Error(fmt::format("the checkpoint's replay buffer holds {} transitions, this run's {}", capacity, capacity_));
  if (size < 0 || size > capacity || head < 0 || head >= capacity || (size < capacity && head != size % capacity))
    throw Error(fmt::format("the checkpoint's replay buffer position ({} of {}, head {}) is not one koop writes", size,
                            capacity, head));
  const auto check = [&](const char* name, Index rows, Index cols) -> const Eigen::MatrixXf& {
    const Eigen::MatrixXf& m = a.get<float>(prefix + name);
    if (m.rows() != rows || m.cols() != cols)
      throw Error(fmt::format("entry '{}{}' is {}x{}, expected {}x{}", prefix, name, m.rows(), m.cols(), rows, cols));
    return m;
  };
  if (size == 0) {
    size_ = head_ = 0;
    return;
  }
  const Index s = size;
  const Eigen::MatrixXf& obs = check("obs", obs_.cols(), s);
  const Eigen::MatrixXf& actions = check("actions", actions_.cols(), s);
  const Eigen::MatrixXf& next = check("next_obs", obs_.cols(), s);
  const Eigen::MatrixXf& rewards = check("rewards", s, 1);
  const Eigen::MatrixXf& terminals = check("terminals", s, 1);
  if (((terminals.array() != 0) && (terminals.array() != 1)).any())
    throw Error(fmt::format("entry '{}terminals' holds a value other than 0 and 1", prefix));
  obs_.topRows(s) = obs.transpose();
  actions_.topRows(s) = actions.transpose();
  next_obs_.topRows(s) = next.transpose();
  rewards_.head(s) = rewards.col(0);
  terminals_.head(s) = terminals.col(0);
  size_ = size;
  head_ = head;
}

}  // namespace koop::rl
