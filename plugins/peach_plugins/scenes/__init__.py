"""Built-in scenes: data generators (FEM + sensing)."""
