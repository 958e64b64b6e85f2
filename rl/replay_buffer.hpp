#pragma once
// SAC's replay buffer: a preallocated ring of float transitions (x, u, r, x', terminal), sampled uniformly over the
// filled part. u is the policy's pre-squash action (the env saw tanh(u) mapped onto its bounds), so the Koopman fit
// sees the exact (x, u, x') triples the policy's latent model is about.

#include <cstdint>
#include <string>

#include "koop/core/eigen.hpp"
#include "koop/core/rng.hpp"
#include "koop/nn/archive.hpp"

namespace koop::rl {

/// A sampled batch; sample() fills it without allocating once it has the batch's size.
struct ReplayBatch {
  Eigen::MatrixXf obs, actions, next_obs;  ///< N x obs, N x act, N x obs
  Eigen::MatrixXf rewards, terminals;     ///< N x 1 each; terminal 1 where the episode ended by the task
};

class ReplayBuffer {
 public:
  using Rows = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  /// Allocates `capacity` transitions of obs_dim and act_dim floats; throws koop::Error for sizes below 1.
  ReplayBuffer(std::int64_t capacity, Index obs_dim, Index act_dim);

  /// Appends one transition, overwriting the oldest once the ring is full.
  void add(const Eigen::Ref<const Eigen::RowVectorXf>& obs, const Eigen::Ref<const Eigen::RowVectorXf>& action,
           float reward, const Eigen::Ref<const Eigen::RowVectorXf>& next_obs, bool terminal);
  /// Fills `out` with `n` transitions drawn uniformly, with replacement, from the filled part.
  void sample(Rng& rng, Index n, ReplayBatch& out) const;

  /// Transitions held (at most the capacity).
  std::int64_t size() const { return size_; }
  std::int64_t capacity() const { return capacity_; }
  /// Where the next transition goes.
  std::int64_t head() const { return head_; }

  /// Writes the filled part and the ring position under prefix; with `contents` false only the position
  /// (a resume then starts from an empty buffer: documented as inexact).
  void save(nn::Archive& a, const std::string& prefix, bool contents) const;
  /// Reads what save() wrote; a buffer saved without contents comes back empty. Throws koop::Error on a size that
  /// does not fit this buffer.
  void load(const nn::Archive& a, const std::string& prefix);

 private:
  std::int64_t capacity_, size_ = 0, head_ = 0;
  Rows obs_, actions_, next_obs_;
  Eigen::VectorXf rewards_, terminals_;
};

}  // namespace koop::rl
