# sim_bridge_node (cipm_sim_bridge.sim_bridge_node): PyBullet, clock master, 2 ms physics step.
# Physics values measured in docs/design.md section 7 (50 solver iterations; rigid contact); the
# stabiliser is stabilizer.py's, on by default and the same for every model. Simulator
# settings are read-only after start-up; bridge and stabiliser settings can change at run time.
sim_bridge_node:
  ros__parameters:
    use_sim_time: false        # the clock master publishes /clock itself
    # simulator (SimulationConfig)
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
    real_time_factor: 1.0      # [-] when lockstep is false
    monitor_max_lag: 2.0       # [s] lockstep: lead over the energy monitor's last sample
    feedback_max_lag: 0.01     # [s] lockstep: lead over the planner's closed loop (when on)
    state_publish_every: 10    # [steps] /odom, /com/measured, /zmp/measured
    clock_publish_every: 25    # [steps] /clock every 50 ms (every node on sim time handles each one)
    startup_time: 0.1          # [s] the clock's reading until the first command
    startup_wait: 2.0          # [s] wall: least time before the 0 -> startup_time jump
    min_state_subscribers: 1   # the jump also waits for this many /joint_states subscribers
                               # (the energy monitor): a late match loses samples
    startup_timeout: 30.0      # [s] wall: most time the jump waits for them
    # stabiliser (StabilizerConfig)
    stabilizer:
      enabled: true
    # push (off: duration 0)
    push:
      duration: 0.0            # [s] e.g. 0.1 with force [10.0, 0.0, 0.0] at mid-walk
