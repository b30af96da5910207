"""cipm_sim_bridge: simulator backend, balance stabiliser, bridge and energy-monitor nodes."""
