"""rendering/accel."""
