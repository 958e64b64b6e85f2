#include "koop/nn/params.hpp"

#include <cmath>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

namespace koop::nn {

template <class S>
void save_params(Archive& a, const ParamList<S>& params, const std::string& prefix) {
  for (const Param<S>* p : params) a.put(prefix + p->name, p->value);
}

template <class S>
void load_params(const Archive& a, const ParamList<S>& params, const std::string& prefix,
                 ScalarConversion conversion) {
  constexpr const char* kMine = std::is_same_v<S, float> ? "float" : "double";
  constexpr const char* kOther = std::is_same_v<S, float> ? "double" : "float";
  using Other = std::conditional_t<std::is_same_v<S, float>, double, float>;
  std::vector<Matrix<S>> values;
  values.reserve(params.size());
  for (const Param<S>* p : params) {
    const std::string key = prefix + p->name;
    if (!a.has(key)) throw Error(fmt::format("parameter '{}' is missing from the file", p->name));
    if (!a.has_matrix<S>(key) && a.has_matrix<Other>(key) && conversion == ScalarConversion::Refuse)
      throw Error(fmt::format("parameter '{}' is {} in the file but {} in the model (load it with "
                              "ScalarConversion::Convert to convert)",
                              p->name, kOther, kMine));
    values.push_back(conversion == ScalarConversion::Convert ? a.get_as<S>(key) : a.get<S>(key));
    const Matrix<S>& m = values.back();
    if (m.rows() != p->value.rows() || m.cols() != p->value.cols())
      throw Error(fmt::format("parameter '{}' is {}x{} in the file but {}x{} in the model", p->name, m.rows(), m.cols(),
                              p->value.rows(), p->value.cols()));
  }
  for (std::size_t k = 0; k < params.size(); ++k) {
    params[k]->value = std::move(values[k]);
    params[k]->touch();
  }
}

namespace {
/// The sum of squares of n values in double, in 32 interleaved partial sums: one sum in order would be a chain
/// of dependent adds (a few cycles per value); the partial sums vectorise, in an order that does not depend on
/// the vector width.
template <class S>
double sum_of_squares(const S* x, Index n) {
  constexpr Index kParts = 32;
  double part[kParts] = {};
  Index i = 0;
  for (; i + kParts <= n; i += kParts)
    for (Index l = 0; l < kParts; ++l) part[l] += static_cast<double>(x[i + l]) * static_cast<double>(x[i + l]);
  for (Index l = 0; i < n; ++i, ++l) part[l] += static_cast<double>(x[i]) * static_cast<double>(x[i]);
  double total = 0;
  for (double p : part) total += p;
  return total;
}
}  // namespace

template <class S>
GradNorm clip_grad_norm(const ParamList<S>& params, double max_norm) {
  double total = 0;
  for (const Param<S>* p : params)
    if (p->requires_grad) total += sum_of_squares(p->grad.data(), p->grad.size());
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
  template void load_params<S>(const Archive&, const ParamList<S>&, const std::string&, ScalarConversion); \
  template GradNorm clip_grad_norm<S>(const ParamList<S>&, double);                      \
  template GradNorm clip_grad_norm<S>(const ParamList<S>&, double, double);
KOOP_PARAMS(float)
KOOP_PARAMS(double)

}  // namespace koop::nn
