"""The package's shared core: what every stage builds on."""
