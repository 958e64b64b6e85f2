#include "koop/envs/walker_terrain.hpp"

#include "koop/envs/walker_constants.hpp"

namespace koop::envs::walker {

namespace {

enum class Feature { Grass = 0, Stump = 1, Stairs = 2, Pit = 3 };
constexpr int kFeatureCount = 4;

double sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

/// The box [x0, x1] × [y0, y1] as a polygon.
std::array<Point, 4> box(double x0, double x1, double y0, double y1) {
  return {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}};
}

}  // namespace

void generate_terrain(bool hardcore, EnvRng& rng, Terrain& out) {
  out.x.clear();
  out.y.clear();
  out.obstacles.clear();
  const double step = kTerrainStep;

  Feature feature = Feature::Grass;
  bool starting = false;  // true on the first vertex of a feature, where its obstacle is laid down
  int counter = kTerrainStartPad;  // vertices left in the current feature
  double y = kTerrainHeight, velocity = 0, feature_start_y = 0;
  int stair_steps = 0, stair_width = 0, stair_dir = 0;

  for (int i = 0; i < kTerrainLength; ++i) {
    const double x = i * step;
    out.x.push_back(x);
    switch (feature) {
      case Feature::Grass:
        // A damped random walk pulled back towards the nominal height; flat over the start pad.
        if (!starting) {
          velocity = 0.8 * velocity + 0.01 * sign(kTerrainHeight - y);
          if (i > kTerrainStartPad) velocity += rng.uniform(-1.0, 1.0) / kScale;
          y += velocity;
        }
        break;
      case Feature::Pit:
        if (starting) {
          counter = rng.integer(3, 5);
          out.obstacles.push_back(box(x, x + step, y - 4 * step, y));
          out.obstacles.push_back(box(x + counter * step, x + (counter + 1) * step, y - 4 * step, y));
          counter += 2;
          feature_start_y = y;
        } else {
          y = feature_start_y;
          if (counter > 1) y -= 4 * step;
        }
        break;
      case Feature::Stump:
        if (starting) {
          counter = rng.integer(1, 3);
          out.obstacles.push_back(box(x, x + counter * step, y, y + counter * step));
        }
        break;
      case Feature::Stairs:
        if (starting) {
          stair_dir = rng.uniform() > 0.5 ? 1 : -1;
          stair_width = rng.integer(4, 5);
          stair_steps = rng.integer(3, 5);
          feature_start_y = y;
          for (int s = 0; s < stair_steps; ++s) {
            const double x0 = x + s * stair_width * step, top = y + s * stair_dir * step;
            out.obstacles.push_back(box(x0, x0 + stair_width * step, top - step, top));
          }
          counter = stair_steps * stair_width;
        } else {
          // The ground line rises (or falls) evenly under the stair boxes; the boxes are what the walker meets.
          const double s = stair_steps * stair_width - counter - stair_dir;
          y = feature_start_y + s / stair_width * stair_dir * step;
        }
        break;
    }
    starting = false;
    out.y.push_back(y);
    if (--counter == 0) {
      counter = rng.integer(kTerrainGrass / 2, kTerrainGrass);
      feature = (feature == Feature::Grass && hardcore) ? static_cast<Feature>(rng.integer(1, kFeatureCount))
                                                         : Feature::Grass;
      starting = true;
    }
  }
}

}  // namespace koop::envs::walker
