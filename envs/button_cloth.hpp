#pragma once
// The cloth of DEDO's Button task (v1), regenerated from its description in DEDO rather than
// read from an OBJ file: a 20 x 20 grid with two 3 x 3-cell holes, hanging as a vertical flap in the plane x = 0.
// Plain geometry, no Bullet: the Button env builds its soft body from this.

#include <array>
#include <vector>

#include "koop/core/eigen.hpp"

namespace koop::envs {

/// The cloth mesh in world coordinates (metres), with the nodes the task names.
struct ButtonCloth {
  std::vector<Eigen::Vector3d> nodes;        ///< 392 nodes: the 400 grid points less the holes' 8 interior ones
  std::vector<std::array<int, 3>> triangles;  ///< 686 triangles, each quad split along its (i, j)–(i+1, j+1) diagonal
  std::array<int, 2> anchors{};              ///< the two free corners the anchors hold: grid (19, 0), then (19, 19)
  std::vector<int> pinned;                   ///< the 20 nodes of the edge at the torso, grid (0, j)
  std::array<std::array<int, 12>, 2> loops{};  ///< the boundary nodes of hole A (goal 0), then of hole B (goal 1)
};

/// The grid's size: i runs away from the pinned edge, j down the flap.
inline constexpr int kClothGrid = 20;

/// The Button cloth: node (i, j) at (0, 0.05 + 0.1501 i, 3.034 − (2.068 / 19) j); nodes in (i, j) order.
ButtonCloth button_cloth();

/// The node index of grid point (i, j), or −1 for a point removed by a hole.
int button_cloth_node(int i, int j);

}  // namespace koop::envs
