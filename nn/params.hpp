#pragma once
// Saving and loading parameters by name, all-or-nothing; global-norm gradient clipping; learning-rate schedules.

#include <string>

#include "koop/nn/archive.hpp"
#include "koop/nn/linear.hpp"

namespace koop::nn {

/// Stores each parameter's value under prefix + its name.
template <class S>
void save_params(Archive& a, const ParamList<S>& params, const std::string& prefix = "param/");
/// Whether load_params takes values stored with the other scalar type (float into a double model or back).
enum class ScalarConversion { Refuse, Convert };

/// Loads every parameter from prefix + its name. Checks all names, scalar types and shapes first and throws
/// koop::Error naming the first mismatch, leaving every parameter unchanged; on success bumps their versions.
/// ScalarConversion::Convert loads a float file into a double model exactly, and a double one into a float model
/// rounded to nearest.
template <class S>
void load_params(const Archive& a, const ParamList<S>& params, const std::string& prefix = "param/",
                 ScalarConversion conversion = ScalarConversion::Refuse);

/// What clip_grad_norm found.
struct GradNorm {
  double norm = 0;       ///< global L2 norm of all gradients before clipping
  bool finite = true;    ///< false if any gradient element is NaN or Inf (then nothing is scaled)
  bool clipped = false;  ///< whether the gradients were scaled down
};

/// Scales all gradients together so that their global L2 norm is at most max_norm (max_norm <= 0: only measure).
template <class S>
GradNorm clip_grad_norm(const ParamList<S>& params, double max_norm);
/// The same for a global norm already measured (e.g. combined from groups that partition params): one scaling pass.
template <class S>
GradNorm clip_grad_norm(const ParamList<S>& params, double max_norm, double norm);

/// A value going linearly from `start` to `end` over `steps` steps, then staying at `end`.
struct LinearSchedule {
  double start = 1.0;
  double end = 0.0;
  std::int64_t steps = 1;
  /// The value at step i (i clamped to [0, steps]).
  double at(std::int64_t i) const {
    if (steps <= 0 || i >= steps) return end;
    if (i <= 0) return start;
    return start + (end - start) * static_cast<double>(i) / static_cast<double>(steps);
  }
};

}  // namespace koop::nn
