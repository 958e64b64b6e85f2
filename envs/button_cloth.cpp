#include "koop/envs/button_cloth.hpp"

namespace koop::envs {

namespace {

constexpr double kRowSpacing = 0.1501;         // along the flap, away from the torso
constexpr double kColumnSpacing = 2.068 / 19;  // down the flap
constexpr double kHingeY = 0.05, kTopZ = 3.034;

/// A hole: the 3 x 3 cells from (i0, j0); its 4 interior grid points are removed.
struct Hole {
  int i0, j0;
  bool has_cell(int i, int j) const { return i >= i0 && i < i0 + 3 && j >= j0 && j < j0 + 3; }
  bool removes(int i, int j) const { return i > i0 && i < i0 + 3 && j > j0 && j < j0 + 3; }
  bool on_loop(int i, int j) const {
    const bool inside = i >= i0 && i <= i0 + 3 && j >= j0 && j <= j0 + 3;
    return inside && (i == i0 || i == i0 + 3 || j == j0 || j == j0 + 3);
  }
};

constexpr Hole kHoles[2] = {{12, 2}, {14, 14}};  // hole A (goal 0), hole B (goal 1)

bool removed(int i, int j) { return kHoles[0].removes(i, j) || kHoles[1].removes(i, j); }

}  // namespace

int button_cloth_node(int i, int j) {
  if (i < 0 || j < 0 || i >= kClothGrid || j >= kClothGrid || removed(i, j)) return -1;
  int index = 0;
  for (int a = 0; a < kClothGrid; ++a)
    for (int b = 0; b < kClothGrid; ++b) {
      if (a == i && b == j) return index;
      if (!removed(a, b)) ++index;
    }
  return -1;
}

ButtonCloth button_cloth() {
  ButtonCloth c;
  std::array<std::array<int, kClothGrid>, kClothGrid> id{};
  for (int i = 0; i < kClothGrid; ++i)
    for (int j = 0; j < kClothGrid; ++j) {
      id[i][j] = -1;
      if (removed(i, j)) continue;
      id[i][j] = static_cast<int>(c.nodes.size());
      c.nodes.emplace_back(0.0, kHingeY + kRowSpacing * i, kTopZ - kColumnSpacing * j);
    }
  for (int i = 0; i + 1 < kClothGrid; ++i)
    for (int j = 0; j + 1 < kClothGrid; ++j) {
      if (kHoles[0].has_cell(i, j) || kHoles[1].has_cell(i, j)) continue;
      c.triangles.push_back({id[i][j], id[i + 1][j], id[i + 1][j + 1]});
      c.triangles.push_back({id[i][j], id[i + 1][j + 1], id[i][j + 1]});
    }
  c.anchors = {id[kClothGrid - 1][0], id[kClothGrid - 1][kClothGrid - 1]};
  for (int j = 0; j < kClothGrid; ++j) c.pinned.push_back(id[0][j]);
  for (int h = 0; h < 2; ++h) {
    int k = 0;
    for (int i = 0; i < kClothGrid; ++i)
      for (int j = 0; j < kClothGrid; ++j)
        if (kHoles[h].on_loop(i, j)) c.loops[static_cast<std::size_t>(h)][static_cast<std::size_t>(k++)] = id[i][j];
  }
  return c;
}

}  // namespace koop::envs
