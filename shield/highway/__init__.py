"""Driving safety on highway-env: the scene adapter, the RSS monitor, the shields' presets."""
