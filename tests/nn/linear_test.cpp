#include <doctest/doctest.h>

#include <type_traits>

#include "approx.hpp"
#include "koop/nn/linear.hpp"

using namespace koop;
using namespace koop::nn;

TEST_CASE_TEMPLATE("Linear computes x W + b on the tape and without it", S, float, double) {
  Rng rng(1);
  Linear<S> layer("fc", {3, 2, Init::Uniform}, rng);
  CHECK(layer.weight.name == "fc.weight");
  CHECK(layer.bias.name == "fc.bias");
  CHECK(layer.in() == 3);
  CHECK(layer.out() == 2);
  Matrix<S> x = rng.normal_matrix<S>(4, 3);
  Matrix<S> expected = x * layer.weight.value;
  expected.rowwise() += layer.bias.value.row(0);
  Tape<S> t;
  CHECK_MAT_NEAR(layer(t, t.constant(x)).value(), expected, 1e-6);
  Matrix<S> y(4, 2);
  layer.infer(x, y);
  CHECK_MAT_NEAR(y, expected, 1e-6);
}

TEST_CASE_TEMPLATE("one state through a wide layer: infer_one and batch-1 infer equal x W + b", S, float, double) {
  Rng rng(3);
  for (const Index in : {255, 256, 300, 512}) {  // below, at and past the streamed path, with and without a tail
    for (const bool bias : {true, false}) {
      Linear<S> layer("fc", {in, 7, Init::Uniform, 1.0, bias}, rng);
      const Matrix<S> x = rng.normal_matrix<S>(1, in);
      Matrix<S> expected = x * layer.weight.value;
      if (bias) expected += layer.bias.value;
      Matrix<S> y(1, 7), y_one(1, 7);
      layer.infer(x, y);
      layer.infer_one(x.data(), y_one.data());
      const double tol = std::is_same_v<S, float> ? 1e-4 : 1e-12;
      CHECK_MAT_NEAR(y, expected, tol);
      CHECK_MAT_NEAR(y_one, expected, tol);
    }
  }
}

TEST_CASE("a Linear without bias has one parameter") {
  Rng rng(2);
  Linear<double> layer("fc", {3, 2, Init::Xavier, 1.0, false}, rng);
  ParamList<double> params;
  layer.collect(params);
  CHECK(params.size() == 1);
  Tape<double> t;
  Matrix<double> x = Matrix<double>::Ones(1, 3);
  CHECK_MAT_NEAR(layer(t, t.constant(x)).value(), Matrix<double>(x * layer.weight.value), 1e-15);
}

TEST_CASE_TEMPLATE("the MLP inference path equals the tape path for every activation", S, float, double) {
  for (Activation a : {Activation::Identity, Activation::Tanh, Activation::Relu, Activation::Elu, Activation::Sigmoid,
                       Activation::Softplus}) {
    CAPTURE(activation_name(a));
    Rng rng(3);
    Mlp<S> net("net", {{5, 16, 16, 3}, a, Activation::Tanh}, rng);
    Matrix<S> x = rng.normal_matrix<S>(7, 5);
    Tape<S> t;
    Matrix<S> tape_out = net(t, t.constant(x)).value();
    typename Mlp<S>::Workspace ws;
    const double tol = std::is_same_v<S, float> ? 1e-6 : 1e-14;
    CHECK_MAT_NEAR(net.infer(x, ws), tape_out, tol);
    CHECK(net.out() == 3);
  }
}

TEST_CASE("MLP parameters are named by layer and collected in order") {
  Rng rng(4);
  Mlp<double> net("phi", {{2, 8, 4}}, rng);
  ParamList<double> params;
  net.collect(params);
  REQUIRE(params.size() == 4);
  CHECK(params[0]->name == "phi.0.weight");
  CHECK(params[3]->name == "phi.1.bias");
  CHECK(params[2]->value.rows() == 8);
}

TEST_CASE("layer and MLP definitions are validated") {
  Rng rng(5);
  CHECK_THROWS_AS(Linear<double>("fc", {0, 2}, rng), Error);
  CHECK_THROWS_AS(Mlp<double>("net", {{4}}, rng), Error);
  Mlp<double> net("net", {{4, 2}}, rng);
  typename Mlp<double>::Workspace ws;
  CHECK_THROWS_WITH_AS(net.infer(Matrix<double>::Ones(1, 3), ws), doctest::Contains("3 columns"), Error);
  CHECK_THROWS_WITH_AS(activation_from_name("swish"), doctest::Contains("tanh"), Error);
  CHECK(activation_from_name("elu") == Activation::Elu);
}
