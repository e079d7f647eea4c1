"""The 3D rod simulator of active worms (supplement sec. 2.2-2.3); see docs/sim_api.md."""
