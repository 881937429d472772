"""The MuJoCo layer: arenas, robots, composed scenes, the real level and rendering."""
