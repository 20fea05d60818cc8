"""Track models of the floating-slab track (no ROS import)."""
