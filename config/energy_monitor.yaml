# Energy model of the energy_monitor_node (cipm_core.energy). SI units.
# Integration rule, gap/duplicate handling and the measures: see cipm_core/energy.py. The
# robot mass of the cost of transport is the URDF's total mass (urdf_path, robot.yaml).
energy_monitor_node:
  ros__parameters:
    use_sim_time: true
    joint_count: 12            # read-only, the 12 contract joints
    expected_dt: 0.002         # [s] physics step of sim_bridge_node
    gap_tolerance: 0.5         # [-] interval > expected_dt * (1 + tol) is a gap
    integrate_gaps: true       # weight the sample after a gap by the whole interval
    motor:                     # 6 N·m class smart servo (Dynamixel MX-64 data, 12 V)
      resistance: 2.9          # [ohm] 12 V / 4.1 A stall
      torque_constant: 0.0073  # [N·m/A] at the motor; k_t * N = 6.0 N·m / 4.1 A
      gear_ratio: 200.0        # [-]
    summary_path: ""           # JSON summary written at shutdown; empty = none
    publish_every: 250         # [samples] /energy/totals every 0.5 s of sim time
    idle_publish_period: 0.5   # [s] wall clock: final totals published when samples stop
    drain_quiet_time: 0.3      # [s] wall clock, at shutdown
    drain_timeout: 3.0         # [s] wall clock, at shutdown
    batch_wait: 0.01           # [s] wall clock: longest a sample waits before its batch is
                               # integrated (batch timer); 0 = integrate each on arrival
    reference_wait: 2.0        # [s] wall clock: longest a sample no /gait/reference chunk
                               # covers yet waits for its chunk (the phase split); 0 = none
