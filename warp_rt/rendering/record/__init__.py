"""rendering/record."""
