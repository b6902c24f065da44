"""rendering/accel/device."""
