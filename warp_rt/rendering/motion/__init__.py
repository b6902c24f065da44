"""rendering/motion."""
