"""rendering/camera/device."""
