//! Camera, light, render settings and scene files (the seed's 9-line config, TOML), in DESIGN's world-space conventions.
