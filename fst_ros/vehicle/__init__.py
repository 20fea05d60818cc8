"""Half-vehicle coupling, harmonic tables and the online solver (no ROS import)."""
