# Joint limits of the lesson's planar 2R arm in MoveIt's joint_limits.yaml format (rad/s,
# rad/s^2, rad/s^3): a made-up teaching robot, with accelerations of a small arm.
joint_limits:
  joint1: {has_velocity_limits: true, max_velocity: 2.0, has_acceleration_limits: true, max_acceleration: 5.0, has_jerk_limits: true, max_jerk: 100.0}
  joint2: {has_velocity_limits: true, max_velocity: 2.0, has_acceleration_limits: true, max_acceleration: 5.0, has_jerk_limits: true, max_jerk: 100.0}
