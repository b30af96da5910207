# sim_bridge_node (cipm_sim_bridge.sim_bridge_node): PyBullet, clock master, 2 ms physics step.
# Values measured in gait-notes section 7 (50 solver iterations; small joint damping; rigid
# contact). The stabiliser gains are gait-notes section 7's (stabilizer.py).
sim_bridge_node:
  ros__parameters:
    use_sim_time: false        # the clock master publishes /clock itself
    gui: false                 # PyBullet window (headless by default)
    dt: 0.002                  # [s] physics step
    solver_iterations: 50
    gravity: 9.81              # [m/s^2]
    lateral_friction: 1.0      # [-]
