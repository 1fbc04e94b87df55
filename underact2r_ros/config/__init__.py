"""Configuration: the one parameter table, node configurations, parameter files."""
