"""rendering/materials/device."""
