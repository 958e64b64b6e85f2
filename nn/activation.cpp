#include "koop/nn/activation.hpp"

#include <fmt/format.h>

namespace koop::nn {

namespace {
constexpr std::pair<Activation, const char*> kNames[] = {
    {Activation::Identity, "identity"}, {Activation::Tanh, "tanh"},       {Activation::Relu, "relu"},
    {Activation::Elu, "elu"},           {Activation::Sigmoid, "sigmoid"}, {Activation::Softplus, "softplus"},
};
}  // namespace

Activation activation_from_name(std::string_view name) {
  std::string known;
  for (auto [a, n] : kNames) {
    if (name == n) return a;
    known += known.empty() ? n : std::string(", ") + n;
  }
  throw Error(fmt::format("unknown activation '{}' (known: {})", name, known));
}

std::string activation_name(Activation a) {
  for (auto [act, n] : kNames)
    if (act == a) return n;
  return "?";
}

}  // namespace koop::nn
