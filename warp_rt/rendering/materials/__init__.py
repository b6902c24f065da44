"""rendering/materials."""
