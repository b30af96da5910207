# sim_bridge_node (cipm_sim_bridge.sim_bridge_node): PyBullet or MuJoCo, clock master, 2 ms step.
# Physics values measured in docs/design.md section 7 (50 solver iterations; rigid contact); the
# stabiliser is stabilizer.py's, on by default and the same for every model. Simulator
# settings are read-only after start-up; bridge and stabiliser settings can change at run time.
sim_bridge_node:
  ros__parameters:
    use_sim_time: false        # the clock master publishes /clock itself
    # simulator (SimulationConfig)
    engine: pybullet           # physics engine: pybullet or mujoco (docs/engines.md)
    gui: false                 # PyBullet window (headless by default)
    dt: 0.002                  # [s] physics step
    solver_iterations: 50
    lateral_friction: 1.0      # [-]
    urdf_path: ""              # empty: the installed cipm_biped.urdf
    trunk_com_offset: [0.0, 0.0, 0.0]  # [m] simulated trunk COM error (the robustness tests use 0.04 in x)
    foot_spinning_friction: 0.0  # [m] torsional friction of the feet's contacts; 0.01 for heel-toe
                                 # walks (docs/design.md section 12), 0 keeps the flat-foot results
    # bridge (BridgeSettings)
    lockstep: true             # step only when commands cover the step (deterministic)
    real_time_factor: 1.0      # [-] when lockstep is false, and after the walk
    exit_after_walk: false     # true: end the bridge (exit 0) at the walk's end; false: stand on
    exit_wait: 10.0            # [s] wall: exit_after_walk's longest wait for the monitor's last report
    standing_publish_every: 10 # [steps] after the walk: /joint_states, /imu/data at 50 Hz
    monitor_max_lag: 2.0       # [s] lockstep: lead over the energy monitor's last sample
    feedback_max_lag: 0.01     # [s] lockstep: lead over the planner's closed loop (when on)
    state_publish_every: 10    # [steps] /odom, /com/measured, /zmp/measured
    clock_publish_every: 25    # [steps] /clock every 50 ms (every node on sim time handles each one)
    imu_publish_every: 1       # [steps] /imu/data on every physics step, like /joint_states
    startup_time: 0.1          # [s] the clock's reading until the first command
    startup_wait: 2.0          # [s] wall: least time before the 0 -> startup_time jump
    min_state_subscribers: 1   # the jump also waits for this many /joint_states subscribers
                               # (the energy monitor): a late match loses samples
    startup_timeout: 30.0      # [s] wall: most time the jump waits for them
    # stabiliser (StabilizerConfig)
    stabilizer:
      enabled: true
      # swing-leg counterweight against a tip towards the stance side (stabilizer.py item 4);
      # 0 = off, as the paper's experiment was measured. 8.0 is the push grid's value.
      swing_abduction_gain: 0.0        # [rad/rad]
      swing_abduction_deadband: 0.02   # [rad] predicted pelvis roll left alone
      swing_abduction_lead: 0.1        # [s] roll predicted with its rate this far ahead
      swing_abduction_limit: 0.4       # [rad] largest swing hip roll offset
    # pelvis IMU on /imu/data (ImuNoise, read-only; all zero: a perfect IMU, the truth).
    # Standard deviations per sample (per physics step); covariance diagonals = std^2.
    imu:
      gyro_noise_std: 0.0          # [rad/s] white noise per axis
      gyro_bias: [0.0, 0.0, 0.0]   # [rad/s] constant, base frame
      accel_noise_std: 0.0         # [m/s^2] white noise per axis
      accel_bias: [0.0, 0.0, 0.0]  # [m/s^2] constant, base frame
      orientation_noise_std: 0.0   # [rad] white noise per world axis (e.g. 0.002)
      seed: 0                      # same seed, same noise
    # push (off: duration 0)
    push:
      duration: 0.0            # [s] e.g. 0.1 with force [10.0, 0.0, 0.0] at mid-walk
