#pragma once
// What pybullet's 3D walkers (HalfCheetahBulletEnv, AntBulletEnv of pybullet_envs) share: a btMultiBody robot on
// a floor, torques power·power_coef·clip(a) held over 4 substeps of 0.004125 s, the observation of
// WalkerBase.calc_state, the reward of WalkerBaseBulletEnv.step and resets with U(−0.1, 0.1) on every joint. A robot
// (half_cheetah.hpp, ant.hpp) adds its model and its alive rule. Bullet stays in the .cpp files.

#include <Eigen/Geometry>

#include <memory>
#include <string>
#include <vector>

#include "koop/envs/env.hpp"

namespace koop::envs {

namespace locomotor {
class LocomotorWorld;
struct Robot;
}  // namespace locomotor

/// Observation: [z − z₀, sin, cos of the angle to the target (1000, 0), 0.3·(vx, vy, vz) in the yaw frame, roll,
/// pitch], then per joint 2(q − mid)/(upper − lower) and 0.1·q̇, then the feet's floor contacts of the previous
/// step, all clipped to ±5. Reward: alive (±1) + progress (−Δdistance/dt) − 2·mean|a·0.1q̇| − 0.1·mean a²
/// − 0.1·(joints beyond 99 % of their range), with the raw action a.
class Locomotor : public Env {
 public:
  ~Locomotor() override;

  /// The actuated joints and the torso's motion, in world coordinates.
  struct State {
    Eigen::VectorXd joint_pos, joint_vel;  ///< in action order (rad, rad/s)
    Eigen::Vector3d torso_position = Eigen::Vector3d::Zero();  ///< the torso's centre of mass (m)
    Eigen::Quaterniond torso_orientation = Eigen::Quaterniond::Identity();
    Eigen::Vector3d torso_velocity = Eigen::Vector3d::Zero();          ///< m/s
    Eigen::Vector3d torso_angular_velocity = Eigen::Vector3d::Zero();  ///< rad/s
  };
  /// The current state.
  State state() const;
  /// Sets the state directly (tests, constructed states); a planar robot keeps only its in-plane parts (x, z,
  /// rotation and spin about y). The episode continues from it; floor contacts stay those of the last step.
  void set_state(const State& s);

  /// The terms of the last step's reward.
  struct RewardTerms {
    double alive = 0, progress = 0, electricity = 0, joints_at_limit = 0;
  };
  /// What the last step's reward was made of.
  const RewardTerms& reward_terms() const { return terms_; }

  /// The model's body names (fixed links and massless root dummies included), in file order.
  std::vector<std::string> body_names() const;
  /// Mass of a body (kg); the torso of a floating robot is "torso". Unknown names throw EnvError.
  double body_mass(const std::string& name) const;
  /// Principal inertia of a body about its centre of mass (kg·m²), from Bullet's calculateLocalInertia.
  Eigen::Vector3d body_inertia(const std::string& name) const;
  /// Sum of all masses (kg).
  double total_mass() const;
  /// The bodies whose floor contacts the observation reports, in its order.
  std::vector<std::string> foot_names() const;
  /// True when the named body had a floor contact point after the last step.
  bool touches_floor(const std::string& name) const;
  /// Lower joint limits (rad), in action order.
  Eigen::VectorXd joint_lower() const;
  /// Upper joint limits (rad), in action order.
  Eigen::VectorXd joint_upper() const;
  /// power·power_coef per joint (N·m at |a| = 1), in action order.
  Eigen::VectorXd max_torques() const;
  /// Roll, pitch, yaw of the torso (pybullet's getEulerFromQuaternion).
  Eigen::Vector3d torso_rpy() const;
  /// Mean (x, y) of pybullet's parts (centres of mass, dummy links and the floor), the walking-target position.
  Eigen::Vector2d parts_centre() const;
  /// The torso height the observation's first entry is measured from (set at reset).
  double initial_z() const { return initial_z_; }

  /// Floor, grid, and the robot's capsules; see half_cheetah.hpp and ant.hpp for the views.
  Scene scene() const override;
  /// Applies the torques and runs the four substeps alone.
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 protected:
  /// How the robot's scene is drawn.
  enum class View { Side, Oblique };

  /// An env for `robot` with time limit `max_episode_steps`; `terminate_when_dead` ends episodes at alive < 0.
  Locomotor(const std::string& name, const locomotor::Robot& robot, int max_episode_steps, bool terminate_when_dead,
            View view);

  /// +1 or −1 from the torso height, its pitch and the feet contacts of the previous step.
  virtual double alive_bonus(double z, double pitch, const Eigen::VectorXd& feet_contact) const = 0;

 private:
  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  void observe(Eigen::Ref<Eigen::VectorXd> obs);
  void apply(const Eigen::VectorXd& action);
  bool sane() const;
  int body_index(const std::string& name) const;

  std::unique_ptr<locomotor::LocomotorWorld> world_;
  std::vector<int> joints_;        // body index per action entry
  std::vector<int> feet_;          // body index per contact entry
  Eigen::VectorXd torques_;        // per action entry
  Eigen::VectorXd max_torque_;     // per action entry
  Eigen::VectorXd joint_rel_pos_;  // 2(q − mid)/(upper − lower), from the last observation
  Eigen::VectorXd joint_speed_;    // 0.1·q̇, from the last observation
  Eigen::VectorXd feet_contact_;   // contacts after the last step, observed one step later
  bool terminate_when_dead_ = false;
  View view_ = View::Side;
  double initial_z_ = 0;
  double pitch_ = 0;               // from the last observation
  double target_dist_ = 0;        // from the last observation
  double potential_ = 0;
  RewardTerms terms_;
};

}  // namespace koop::envs
