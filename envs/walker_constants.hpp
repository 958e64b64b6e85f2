#pragma once
// BipedalWalker's model constants (Gymnasium's bipedal_walker.py), in Box2D units (metres) unless the name says pixels.

namespace koop::envs::walker {

inline constexpr double kFps = 50;
inline constexpr double kScale = 30;  // pixels per metre in the original pixel-unit constants
inline constexpr int kVelocityIterations = 180;
inline constexpr int kPositionIterations = 60;
inline constexpr double kGravity = -10;

inline constexpr double kMotorsTorque = 80;
inline constexpr double kSpeedHip = 4;
inline constexpr double kSpeedKnee = 6;
inline constexpr double kLidarRange = 160 / kScale;
inline constexpr double kInitialRandom = 5;  // bound of the random horizontal push on the hull at reset

inline constexpr double kHullPolygonPixels[5][2] = {{-30, 9}, {6, 9}, {34, 1}, {34, -8}, {-30, -8}};
inline constexpr double kLegDown = -8 / kScale;
inline constexpr double kLegWidth = 8 / kScale, kLegHeight = 34 / kScale;
inline constexpr double kLowerLegWidth = 0.8 * kLegWidth;

inline constexpr double kViewportWidth = 600, kViewportHeight = 400;  // pixels; scale velocities and the camera

inline constexpr double kTerrainStep = 14 / kScale;
inline constexpr int kTerrainLength = 200;  // vertices
inline constexpr double kTerrainHeight = kViewportHeight / kScale / 4;
inline constexpr int kTerrainGrass = 10;
inline constexpr int kTerrainStartPad = 20;
inline constexpr double kFriction = 2.5;

inline constexpr double kHullDensity = 5.0, kHullFriction = 0.1;
inline constexpr double kLegDensity = 1.0, kLegFriction = 0.2;  // Box2D's default friction for the legs
inline constexpr unsigned kTerrainCategory = 0x0001;
inline constexpr unsigned kWalkerCategory = 0x0020;

inline constexpr double kHipLower = -0.8, kHipUpper = 1.1;
inline constexpr double kKneeLower = -1.6, kKneeUpper = -0.1;
inline constexpr double kLegStartAngle = 0.05;  // legs start at ±0.05 rad; the hips' reference angles match

inline constexpr double kStartX = kTerrainStep * kTerrainStartPad / 2;
inline constexpr double kStartY = kTerrainHeight + 2 * kLegHeight;
inline constexpr double kFinishX = (kTerrainLength - kTerrainGrass) * kTerrainStep;

inline constexpr double kFallReward = -100;
inline constexpr double kTorqueCost = 0.00035 * kMotorsTorque;  // per unit |action| per joint per step

}  // namespace koop::envs::walker
