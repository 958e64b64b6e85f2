#include "koop/envs/walker_world.hpp"

#include <cmath>

#include "koop/envs/walker_constants.hpp"

namespace koop::envs::walker {

namespace {

b2Vec2 vec(double x, double y) { return b2Vec2(static_cast<float>(x), static_cast<float>(y)); }

bool finite_vec(const b2Vec2& v) { return std::isfinite(v.x) && std::isfinite(v.y); }

/// A fixture definition with the walker's collision filter: its parts meet the terrain, never each other.
b2FixtureDef walker_fixture(const b2Shape* shape, double density, double friction) {
  b2FixtureDef fd;
  fd.shape = shape;
  fd.density = static_cast<float>(density);
  fd.friction = static_cast<float>(friction);
  fd.restitution = 0;
  fd.filter.categoryBits = kWalkerCategory;
  fd.filter.maskBits = kTerrainCategory;
  return fd;
}

/// A revolute joint with motor and limits enabled. Box2D measures joint angles from the reference angle, so it is
/// set to the bodies' initial relative angle: a joint reads 0 where the legs start.
b2RevoluteJointDef motor_joint(b2Body* a, b2Body* b, b2Vec2 anchor_a, b2Vec2 anchor_b, double lower, double upper,
                               double speed) {
  b2RevoluteJointDef jd;
  jd.bodyA = a;
  jd.bodyB = b;
  jd.localAnchorA = anchor_a;
  jd.localAnchorB = anchor_b;
  jd.referenceAngle = b->GetAngle() - a->GetAngle();
  jd.enableMotor = true;
  jd.enableLimit = true;
  jd.maxMotorTorque = static_cast<float>(kMotorsTorque);
  jd.motorSpeed = static_cast<float>(speed);
  jd.lowerAngle = static_cast<float>(lower);
  jd.upperAngle = static_cast<float>(upper);
  return jd;
}

}  // namespace

void WalkerWorld::build(bool hardcore, EnvRng& rng) {
  world_.reset();
  world_.emplace(vec(0, kGravity));
  world_->SetContactListener(this);
  game_over_ = false;
  foot_contact_ = {false, false};
  generate_terrain(hardcore, rng, terrain_);
  build_terrain_body();
  build_walker(rng);
}

void WalkerWorld::build_terrain_body() {
  // One static body carries every ground edge and obstacle: contacts and ray casts are per fixture anyway.
  b2BodyDef bd;
  bd.type = b2_staticBody;
  terrain_body_ = world_->CreateBody(&bd);
  b2FixtureDef fd;
  fd.friction = static_cast<float>(kFriction);
  fd.filter.categoryBits = kTerrainCategory;
  b2EdgeShape edge;
  fd.shape = &edge;
  for (std::size_t i = 0; i + 1 < terrain_.x.size(); ++i) {
    edge.SetTwoSided(vec(terrain_.x[i], terrain_.y[i]), vec(terrain_.x[i + 1], terrain_.y[i + 1]));
    terrain_body_->CreateFixture(&fd);
  }
  ground_.clear();
  for (std::size_t i = 0; i < terrain_.x.size(); ++i) ground_.push_back(vec(terrain_.x[i], terrain_.y[i]));
  boxes_.clear();
  b2PolygonShape poly;
  fd.shape = &poly;
  for (const auto& quad : terrain_.obstacles) {
    b2Vec2 v[4];
    for (int k = 0; k < 4; ++k) v[k] = vec(quad[k].x, quad[k].y);
    poly.Set(v, 4);
    terrain_body_->CreateFixture(&fd);
    boxes_.push_back({b2Min(v[0], v[2]), b2Max(v[0], v[2])});
  }
}

void WalkerWorld::build_walker(EnvRng& rng) {
  b2BodyDef bd;
  bd.type = b2_dynamicBody;
  bd.position = vec(kStartX, kStartY);
  hull_ = world_->CreateBody(&bd);
  b2Vec2 hull_points[5];
  for (int k = 0; k < 5; ++k)
    hull_points[k] = vec(kHullPolygonPixels[k][0] / kScale, kHullPolygonPixels[k][1] / kScale);
  b2PolygonShape hull_shape;
  hull_shape.Set(hull_points, 5);
  const b2FixtureDef hull_fd = walker_fixture(&hull_shape, kHullDensity, kHullFriction);
  hull_->CreateFixture(&hull_fd);
  hull_->ApplyForceToCenter(vec(rng.uniform(-kInitialRandom, kInitialRandom), 0), true);

  b2PolygonShape upper_shape, lower_shape;
  upper_shape.SetAsBox(static_cast<float>(kLegWidth / 2), static_cast<float>(kLegHeight / 2));
  lower_shape.SetAsBox(static_cast<float>(kLowerLegWidth / 2), static_cast<float>(kLegHeight / 2));
  const b2FixtureDef upper_fd = walker_fixture(&upper_shape, kLegDensity, kLegFriction);
  const b2FixtureDef lower_fd = walker_fixture(&lower_shape, kLegDensity, kLegFriction);
  for (int side = 0; side < 2; ++side) {
    const double sgn = side == 0 ? -1.0 : 1.0;
    bd.angle = static_cast<float>(sgn * kLegStartAngle);
    bd.position = vec(kStartX, kStartY - kLegHeight / 2 - kLegDown);
    b2Body* upper = world_->CreateBody(&bd);
    upper->CreateFixture(&upper_fd);
    const b2RevoluteJointDef hip = motor_joint(hull_, upper, vec(0, kLegDown), vec(0, kLegHeight / 2), kHipLower,
                                               kHipUpper, sgn);
    bd.position = vec(kStartX, kStartY - 1.5 * kLegHeight - kLegDown);
    b2Body* lower = world_->CreateBody(&bd);
    lower->CreateFixture(&lower_fd);
    const b2RevoluteJointDef knee = motor_joint(upper, lower, vec(0, -kLegHeight / 2), vec(0, kLegHeight / 2),
                                                kKneeLower, kKneeUpper, 1.0);
    legs_[2 * side] = upper;
    legs_[2 * side + 1] = lower;
    joints_[2 * side] = static_cast<b2RevoluteJoint*>(world_->CreateJoint(&hip));
    joints_[2 * side + 1] = static_cast<b2RevoluteJoint*>(world_->CreateJoint(&knee));
  }
}

void WalkerWorld::apply_action(const double* action) {
  for (int j = 0; j < 4; ++j) {
    const double a = action[j];
    const double speed = (j % 2 == 0) ? kSpeedHip : kSpeedKnee;
    joints_[j]->SetMotorSpeed(static_cast<float>(a > 0 ? speed : (a < 0 ? -speed : 0.0)));
    joints_[j]->SetMaxMotorTorque(static_cast<float>(kMotorsTorque * std::min(std::abs(a), 1.0)));
  }
}

void WalkerWorld::step() { world_->Step(static_cast<float>(1 / kFps), kVelocityIterations, kPositionIterations); }

void WalkerWorld::move_walker(double dx, double dy) {
  const b2Vec2 d = vec(dx, dy);
  hull_->SetTransform(hull_->GetPosition() + d, hull_->GetAngle());
  for (b2Body* leg : legs_) leg->SetTransform(leg->GetPosition() + d, leg->GetAngle());
}

bool WalkerWorld::finite() const {
  auto body_finite = [](const b2Body* b) {
    return finite_vec(b->GetPosition()) && finite_vec(b->GetLinearVelocity()) && std::isfinite(b->GetAngle()) &&
           std::isfinite(b->GetAngularVelocity());
  };
  if (!body_finite(hull_)) return false;
  for (const b2Body* leg : legs_)
    if (!body_finite(leg)) return false;
  return true;
}

void WalkerWorld::BeginContact(b2Contact* contact) {
  const b2Body* a = contact->GetFixtureA()->GetBody();
  const b2Body* b = contact->GetFixtureB()->GetBody();
  if (a == hull_ || b == hull_) game_over_ = true;
  for (int foot = 0; foot < 2; ++foot)
    if (a == legs_[2 * foot + 1] || b == legs_[2 * foot + 1]) foot_contact_[foot] = true;
}

void WalkerWorld::EndContact(b2Contact* contact) {
  const b2Body* a = contact->GetFixtureA()->GetBody();
  const b2Body* b = contact->GetFixtureB()->GetBody();
  for (int foot = 0; foot < 2; ++foot)
    if (a == legs_[2 * foot + 1] || b == legs_[2 * foot + 1]) foot_contact_[foot] = false;
}

}  // namespace koop::envs::walker
