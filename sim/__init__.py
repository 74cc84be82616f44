"""MuJoCo simulation backend, models and GelSight simulation."""
