# Joint limits of the Franka Emika Panda in MoveIt's joint_limits.yaml format, SI units
# (rad/s, rad/s^2, rad/s^3). Read by scopt's time parameterization (scopt.timing); the
# values override the URDF's where they are tighter, as in MoveIt.
#
# Source: Franka Emika, "Robot and interface specifications" (the FCI datasheet), joint space
# limits: max velocity 2.1750 rad/s (joints 1-4) and 2.6100 rad/s (5-7); max acceleration
# 15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2; max jerk 7500, 3750, 5000, 6250, 7500, 10000,
# 10000 rad/s^3. (The URDF's velocity limits, 2.3925 and 2.8710, are 10 % above the
# datasheet's, so the datasheet's velocities are given here too.)
#
# These are the robot's published limits, not comfortable operating values: MoveIt's
# panda_moveit_config ships a quarter of these accelerations (3.75 ... 5) and a default
# scaling of 0.1. scopt keeps the physical limits in the file and lets the caller scale
# them (`retime(velocity_scaling=..., acceleration_scaling=...)`, `--velocity-scaling`,
# `--acceleration-scaling`), so there is one source of truth and 1.0 means "as fast as
# the robot allows".
default_velocity_scaling_factor: 1.0
default_acceleration_scaling_factor: 1.0
joint_limits:
  panda_joint1: {has_velocity_limits: true, max_velocity: 2.1750, has_acceleration_limits: true, max_acceleration: 15.0, has_jerk_limits: true, max_jerk: 7500.0}
  panda_joint2: {has_velocity_limits: true, max_velocity: 2.1750, has_acceleration_limits: true, max_acceleration: 7.5, has_jerk_limits: true, max_jerk: 3750.0}
  panda_joint3: {has_velocity_limits: true, max_velocity: 2.1750, has_acceleration_limits: true, max_acceleration: 10.0, has_jerk_limits: true, max_jerk: 5000.0}
  panda_joint4: {has_velocity_limits: true, max_velocity: 2.1750, has_acceleration_limits: true, max_acceleration: 12.5, has_jerk_limits: true, max_jerk: 6250.0}
  panda_joint5: {has_velocity_limits: true, max_velocity: 2.6100, has_acceleration_limits: true, max_acceleration: 15.0, has_jerk_limits: true, max_jerk: 7500.0}
  panda_joint6: {has_velocity_limits: true, max_velocity: 2.6100, has_acceleration_limits: true, max_acceleration: 20.0, has_jerk_limits: true, max_jerk: 10000.0}
  panda_joint7: {has_velocity_limits: true, max_velocity: 2.6100, has_acceleration_limits: true, max_acceleration: 20.0, has_jerk_limits: true, max_jerk: 10000.0}
