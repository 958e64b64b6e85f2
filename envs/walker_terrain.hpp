#pragma once
// BipedalWalker's terrain as plain geometry (as bipedal_walker.py generates it): the ground profile's vertices and, in hardcore
// mode, the static obstacle polygons (pit walls, stumps, stairs). Box2D bodies are made from it elsewhere, so the
// generator can be tested on its own.

#include <array>
#include <vector>

#include "koop/envs/rng.hpp"
#include "koop/envs/scene.hpp"

namespace koop::envs::walker {

/// One generated track.
struct Terrain {
  std::vector<double> x, y;                       ///< kTerrainLength ground vertices, x ascending
  std::vector<std::array<Point, 4>> obstacles;    ///< axis-aligned boxes standing on or sunk into the ground
};

/// Generates a track into `out`, reusing its storage. Normal mode is grass only; hardcore mode follows each grass
/// stretch with a stump, stairs or a pit chosen at random.
void generate_terrain(bool hardcore, EnvRng& rng, Terrain& out);

}  // namespace koop::envs::walker
