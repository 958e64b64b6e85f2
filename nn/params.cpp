#include "nn/params.hpp"

#include <cmath>

#include <fmt/format.h>

namespace koop::nn {

template <class S>
void save_params(Archive& a, const ParamList<S>& params, const std::string& prefix) {
  for (const Param<S>* p : params) a.put(prefix + p->name, p->value);
}

template <class S>
void load_params(const Archive& a, const ParamList<S>& params, const std::string& prefix) {
  for (const Param<S>* p : params) {
    const std::string key = prefix + p->name;
    if (!a.has(key)) throw Error(fmt::format("parameter '{}' is missing from the file", p->name));
    const Matrix<S>& m = a.get<S>(key);
    if (m.rows() != p->value.rows() || m.cols() != p->value.cols())
      throw Error(fmt::format("parameter '{}' is {}x{} in the file but {}x{} in the model", p->name, m.rows(), m.cols(),
                              p->value.rows(), p->value.cols()));
  }
  for (Param<S>* p : params) {
    p->value = a.get<S>(prefix + p->name);
    p->touch();
  }
}

template <class S>
GradNorm clip_grad_norm(const ParamList<S>& params, double max_norm) {
  double total = 0;
  for (const Param<S>* p : params) {
    if (!p->requires_grad) continue;
    total += p->grad.template cast<double>().squaredNorm();
  }
  return clip_grad_norm(params, max_norm, std::sqrt(total));
}

template <class S>
GradNorm clip_grad_norm(const ParamList<S>& params, double max_norm, double norm) {
  GradNorm r;
  r.norm = norm;
  r.finite = std::isfinite(r.norm);
  if (r.finite && max_norm > 0 && r.norm > max_norm) {
    const auto scale = static_cast<S>(max_norm / (r.norm + 1e-6));
    for (Param<S>* p : params)
      if (p->requires_grad) p->grad *= scale;
    r.clipped = true;
  }
  return r;
}

#define KOOP_PARAMS(S)                                                                   \
  template void save_params<S>(Archive&, const ParamList<S>&, const std::string&);       \
  template void load_params<S>(const Archive&, const ParamList<S>&, const std::string&); \
  template GradNorm clip_grad_norm<S>(const ParamList<S>&, double);                      \
  template GradNorm clip_grad_norm<S>(const ParamList<S>&, double, double);
KOOP_PARAMS(float)
KOOP_PARAMS(double)

}  // namespace koop::nn
