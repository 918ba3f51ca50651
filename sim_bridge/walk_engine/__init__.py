"""The black-box walk engine: ZMP preview control of the LIPM, footsteps, leg IK (sim_bridge only)."""
