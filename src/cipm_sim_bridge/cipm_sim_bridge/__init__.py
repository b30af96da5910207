"""cipm_sim_bridge: PyBullet simulation of the 12-DOF biped, and energy accounting."""
