"""A user's extensions of the DUCCT platform, outside its package (docs/extending.md)."""
