"""Command-line tools of aicon_ros (console scripts)."""
