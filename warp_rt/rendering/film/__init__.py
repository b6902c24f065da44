"""rendering/film."""
