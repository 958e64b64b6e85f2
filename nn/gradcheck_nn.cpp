// gradcheck cases for the nn layers: Linear with each init, and MLPs with every activation.

#include <fmt/format.h>

#include "koop/nn/gradcheck_nn.hpp"
#include "koop/nn/linear.hpp"

namespace koop::nn {

namespace {

/// A case checking an MLP's output with respect to its parameters and its input.
GradcheckCase mlp_case(const std::string& name, typename Mlp<double>::Def def) {
  return {name, "nn", [name, def](const GradcheckOptions& o) {
            Rng rng(o.seed);
            Mlp<double> net("mlp", def, rng);
            Param<double> x("x", rng.normal_matrix<double>(5, def.widths.front()));
            ParamList<double> params;
            net.collect(params);
            params.push_back(&x);
            GradcheckResult r = gradcheck(params, [&](Tape<double>& t) { return net(t, t.param(x)); }, o);
            r.name = name;
            r.shapes = "5x" + std::to_string(def.widths.front());
            for (std::size_t i = 1; i < def.widths.size(); ++i) r.shapes += "->" + std::to_string(def.widths[i]);
            return r;
          }};
}

}  // namespace

void register_nn_cases(GradcheckRegistry& registry) {
  for (Init init : {Init::Orthogonal, Init::Xavier, Init::Uniform}) {
    const char* tag = init == Init::Orthogonal ? "orthogonal" : init == Init::Xavier ? "xavier" : "uniform";
    registry.add(mlp_case(fmt::format("nn.linear[{}]", tag), {{4, 3}, Activation::Identity, Activation::Identity, init}));
  }
  for (Activation a : {Activation::Tanh, Activation::Relu, Activation::Elu, Activation::Sigmoid, Activation::Softplus})
    registry.add(mlp_case(fmt::format("nn.mlp[{}]", activation_name(a)), {{3, 6, 5, 2}, a, Activation::Identity}));
  registry.add(mlp_case("nn.mlp[tanh output]", {{3, 4, 2}, Activation::Tanh, Activation::Tanh}));
}

}  // namespace koop::nn
